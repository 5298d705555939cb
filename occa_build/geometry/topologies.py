"""Base quad meshes for each ``topology.kind``; every generator returns a QuadMesh."""

from __future__ import annotations

import numpy as np

from occa_build.geometry.quadmesh import QuadMesh


def catenoid(radius: float, separation: float, around: int, along: int) -> QuadMesh:
    """Two coaxial rings (radius, z = -h/2 and +h/2) joined by a cylinder of quads.

    ``around`` quads around the axis, ``along`` quads between the rings. Faces are
    counter-clockwise seen from outside (normals point away from the axis). Both rings fixed.
    """
    theta = 2.0 * np.pi * np.arange(around) / around
    z = np.linspace(-separation / 2.0, separation / 2.0, along + 1)
    ring = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    vertices = np.concatenate(
        [np.repeat(ring[None], along + 1, axis=0), np.repeat(z, around)[:, None].reshape(along + 1, around, 1)],
        axis=2,
    ).reshape(-1, 3)
    i = np.arange(around)
    j = np.arange(along)[:, None]
    a = j * around + i
    b = j * around + (i + 1) % around
    faces = np.stack([a, b, b + around, a + around], axis=-1).reshape(-1, 4)
    fixed = np.zeros(len(vertices), bool)
    fixed[:around] = True
    fixed[-around:] = True
    return QuadMesh(vertices, faces, fixed)
