"""Quad pipe networks (like Rhino's SubDMultiPipe): tubes along branches, glued at nodes.

Each branch is a tube of ``sides`` quads around and ``segments`` along. A node with one
branch is an open end: a fixed boundary circle. At a node with k >= 2 branches the legs are
ordered cyclically about a node axis; every leg's end profile is split at the two poles
(on the axis) into two arcs of sides/2 edges, and each arc is glued to the facing arc of the
neighbouring leg. No faces are added: the poles get valence 2k, every other vertex stays
regular (valence 4), and strips along one leg continue into its two neighbours.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from occa_build.geometry.curves import Base, BoundaryCurve, perpendicular
from occa_build.geometry.quadmesh import QuadMesh


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def node_axis(directions: np.ndarray) -> np.ndarray:
    """Default pole axis of a node: the direction the legs are most perpendicular to."""
    if len(directions) == 2:
        c = np.cross(directions[0], directions[1])
        axis = perpendicular(directions[0]) if np.linalg.norm(c) < 1e-9 else _unit(c)
    else:
        axis = np.linalg.svd(directions)[2][-1]
    k = int(np.argmax(np.abs(axis)))
    return axis if axis[k] > 0 else -axis


def _frame(u: np.ndarray, towards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit e1 (``towards`` projected perpendicular to ``u``) and e2 = u x e1."""
    e1 = _unit(towards - (towards @ u) * u)
    return e1, np.cross(u, e1)


def pipe_network(
    nodes: np.ndarray,
    branches: Sequence[tuple[int, int]],
    radius: float,
    sides: int = 8,
    segments: int = 4,
    node_axes: np.ndarray | None = None,
) -> Base:
    """Quad tubes of ``radius`` along ``branches`` (node index pairs), open ends fixed.

    ``node_axes`` (N, 3) optionally sets each junction's pole axis (zero rows = automatic:
    the legs' least-squares normal). Faces: edge 0/2 around the tube, 1/3 along it; outward
    normals. Raises ValueError for odd ``sides``, unused or duplicate nodes/branches, legs
    parallel to their node axis, or branches too short for the radius.
    """
    nodes = np.asarray(nodes, np.float64).reshape(-1, 3)
    br = np.asarray(branches, np.int64).reshape(-1, 2)
    if sides < 4 or sides % 2:
        raise ValueError(f"sides must be even and >= 4, got {sides}")
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    if radius <= 0:
        raise ValueError("radius must be positive")
    if br.size and (br.min() < 0 or br.max() >= len(nodes)):
        raise ValueError("branch refers to a node that does not exist")
    if np.any(br[:, 0] == br[:, 1]):
        raise ValueError(f"branch {int(np.flatnonzero(br[:, 0] == br[:, 1])[0])} joins a node to itself")
    if len(np.unique(np.sort(br, axis=1), axis=0)) != len(br):
        raise ValueError("two branches join the same pair of nodes")
    degree = np.bincount(br.reshape(-1), minlength=len(nodes))
    if np.any(degree == 0):
        raise ValueError(f"node {int(np.flatnonzero(degree == 0)[0])} has no branch")
    lengths = np.linalg.norm(nodes[br[:, 1]] - nodes[br[:, 0]], axis=1)
    if np.any(lengths <= 0):
        raise ValueError(f"branch {int(np.flatnonzero(lengths <= 0)[0])} has zero length")
    half = sides // 2

    verts: list[np.ndarray] = []
    count = 0

    def add(p: np.ndarray) -> np.ndarray:
        nonlocal count
        p = np.asarray(p, np.float64).reshape(-1, 3)
        verts.append(p)
        idx = np.arange(count, count + len(p))
        count += len(p)
        return idx

    axes: dict[int, np.ndarray] = {}
    station: dict[tuple[int, int], float] = {}
    end_ring: dict[tuple[int, int], np.ndarray] = {}
    for c in np.flatnonzero(degree >= 2).tolist():
        legs = [(b, 0) for b in np.flatnonzero(br[:, 0] == c)] + [(b, 1) for b in np.flatnonzero(br[:, 1] == c)]
        legs.sort()
        u = _unit(np.array([nodes[br[b, 1 - e]] - nodes[c] for b, e in legs]))
        given = None if node_axes is None else np.asarray(node_axes, float)[c]
        n = node_axis(u) if given is None or not np.any(given) else _unit(given)
        if np.any(np.abs(u @ n) > 0.95):
            raise ValueError(f"node {c}: a branch runs (almost) along the node axis; give node_axes for it")
        axes[c] = n
        g1 = _unit(u[0] - (u[0] @ n) * n)
        g2 = np.cross(n, g1)
        proj = u - np.outer(u @ n, n)
        order = np.lexsort((np.arange(len(legs)), np.round(np.arctan2(proj @ g2, proj @ g1) % (2 * np.pi), 12)))
        legs = [legs[k] for k in order]
        u = u[order]
        cosang = np.clip(u @ u.T, -1.0, 1.0)
        np.fill_diagonal(cosang, -1.0)
        theta = np.arccos(cosang.max(axis=1))
        t = radius / np.tan(theta / 2.0)
        k = len(legs)
        phi = np.pi * np.arange(half + 1) / half

        def ring_point(i: int, ang: np.ndarray) -> np.ndarray:
            e1, e2 = _frame(u[i], n)
            return nodes[c] + t[i] * u[i] + radius * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2))

        pole_p = add(np.mean([ring_point(i, np.array([0.0]))[0] for i in range(k)], axis=0))[0]
        pole_m = add(np.mean([ring_point(i, np.array([np.pi]))[0] for i in range(k)], axis=0))[0]
        arcs = []
        for i in range(k):
            j = (i + 1) % k
            mid = 0.5 * (ring_point(i, -phi[1:-1]) + ring_point(j, phi[1:-1]))
            arcs.append(np.concatenate([[pole_p], add(mid), [pole_m]]))
        for i, (b, e) in enumerate(legs):
            inc, dec = arcs[(i - 1) % k], arcs[i]
            if e == 0:
                ring = np.concatenate([inc[:-1], dec[::-1][:-1]])
            else:
                ring = np.concatenate([dec[:-1], inc[::-1][:-1]])
            end_ring[(int(b), e)] = ring
            station[(int(b), e)] = float(t[i])

    faces, curves, fixed_idx = [], [], []
    for b, (i, j) in enumerate(br.tolist()):
        length = lengths[b]
        u = (nodes[j] - nodes[i]) / length
        f1 = perpendicular(u)
        f2 = np.cross(u, f1)

        def angle(v: np.ndarray) -> float:
            return float(np.arctan2(v @ f2, v @ f1))

        psi_i = angle(axes[i]) if i in axes else 0.0
        step = 2.0 * np.pi / sides
        if j in axes:
            delta = (angle(axes[j]) - psi_i) % (2.0 * np.pi)
            q_j = int(np.round(delta / step)) % sides
            twist = (delta - q_j * step + np.pi) % (2.0 * np.pi) - np.pi
        else:
            q_j, twist = 0, 0.0
        t0 = station.get((b, 0), 0.0)
        t1 = length - station.get((b, 1), 0.0)
        if t1 - t0 <= 1e-9 * length:
            raise ValueError(
                f"branch {b} ({i}-{j}) is too short for radius {radius:g}: the junctions at its ends "
                "overlap; lengthen it or use a smaller radius"
            )
        rings = []
        for k in range(segments + 1):
            if k == 0 and (b, 0) in end_ring:
                rings.append(end_ring[(b, 0)])
                continue
            if k == segments and (b, 1) in end_ring:
                rings.append(np.roll(end_ring[(b, 1)], q_j))
                continue
            s = k / segments
            ang = psi_i + step * np.arange(sides) + s * twist
            centre = nodes[i] + (t0 + (t1 - t0) * s) * u
            idx = add(centre + radius * (np.outer(np.cos(ang), f1) + np.outer(np.sin(ang), f2)))
            rings.append(idx)
            if k in (0, segments):
                fixed_idx.append(idx)
                curves.append(BoundaryCurve("circle", idx, centre=centre, normal=u, radius=radius))
        r = np.stack(rings)
        q = np.arange(sides)
        a, a1 = r[:-1][:, q], r[:-1][:, (q + 1) % sides]
        c1, c0 = r[1:][:, (q + 1) % sides], r[1:][:, q]
        faces.append(np.stack([a, a1, c1, c0], axis=-1).reshape(-1, 4))
    vertices = np.concatenate(verts)
    fixed = np.zeros(len(vertices), bool)
    if fixed_idx:
        fixed[np.concatenate(fixed_idx)] = True
    return Base(QuadMesh(vertices, np.concatenate(faces), fixed), tuple(curves))
