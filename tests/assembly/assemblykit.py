"""Test inputs for assembly: the Occa mesh as a Kit, small meshes, and random strip graphs."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from occa_build.assembly.kit import Kit, kit_from_quadmesh
from occa_build.geometry.quadmesh import strips
from occa_build.geometry.subdivision import refine_strips
from occa_build.geometry.topologies import catenoid, occa

OCCA_BOX = (3300.0, 2800.0, 2200.0)


def kit_from_faces(vertices: np.ndarray, faces: np.ndarray, **kw) -> Kit:
    """Inner = the family whose strips are all closed (else crossing 1), outer = the other."""
    fam = [strips(faces, c) for c in (0, 1)]
    closed = [all(c for _, c in f) for f in fam]
    ic = 0 if closed[0] and not closed[1] else 1
    return kit_from_quadmesh(vertices, faces, [f for f, _ in fam[ic]], [f for f, _ in fam[1 - ic]], ic, **kw)


@lru_cache(maxsize=1)
def occa_kit() -> Kit:
    mesh = refine_strips(occa()).mesh
    return kit_from_faces(mesh.vertices, mesh.faces)


@lru_cache(maxsize=1)
def occa_assembly():
    """Kit, grouping (4 groups in OCCA_BOX), plan and 4-point suspension of the Occa."""
    from occa_build.assembly.groups import partition
    from occa_build.assembly.sequence import plan
    from occa_build.assembly.suspension import suspend

    kit = occa_kit()
    grouping = partition(kit, 4, OCCA_BOX)
    return kit, grouping, plan(kit, grouping), suspend(kit, 4)


def tube_kit(around: int = 12, along: int = 6, radius: float = 300.0, height: float = 400.0) -> Kit:
    """A small open tube: closed rings inside, straight strips outside."""
    mesh = catenoid(radius, height, around, along).mesh
    return kit_from_faces(mesh.vertices, mesh.faces)


def random_kit(n_inner: int, n_outer: int, extra: np.ndarray, seed: int) -> Kit:
    """A connected random bipartite strip graph: a spanning tree plus ``extra`` rivets (repeats allowed).

    Each strip is a small random ribbon; rivets sit between the two strips they join.
    """
    rng = np.random.default_rng(seed)
    n = n_inner + n_outer
    colour = np.array(["inner"] * n_inner + ["outer"] * n_outer)
    order = rng.permutation(n)
    other = int(np.flatnonzero(colour[order] != colour[order[0]])[0])
    order[[1, other]] = order[[other, 1]]
    edges: list[tuple[int, int]] = []
    for k in range(1, n):
        a = int(order[k])
        pool = [int(b) for b in order[:k] if colour[b] != colour[a]]
        b = pool[int(rng.integers(len(pool)))]
        edges.append((a, b))
    inner_idx, outer_idx = np.arange(n_inner), np.arange(n_inner, n)
    for e in np.asarray(extra, np.int64).reshape(-1, 2):
        edges.append((int(inner_idx[e[0] % n_inner]), int(outer_idx[e[1] % n_outer])))
    pairs = sorted((a, b) if colour[a] == "inner" else (b, a) for a, b in edges)
    centre = rng.uniform(0.0, 1000.0, (n, 3))
    quad = np.array([[0, 0, 0], [40, 0, 0], [40, 40, 0], [0, 40, 0]], float)
    ribbons = tuple((centre[i] + quad)[None] for i in range(n))
    ri = np.array([p[0] for p in pairs], np.int64)
    ro = np.array([p[1] for p in pairs], np.int64)
    rc = 0.5 * (centre[ri] + centre[ro])
    tags = tuple(f"{'B' if colour[i] == 'inner' else 'W'}-{i:03d}" for i in range(n))
    mass = rng.uniform(0.5, 1.5, n)
    return Kit(tags, tuple(colour.tolist()), mass, np.full(n, 100.0), ribbons, rc, ri, ro)
