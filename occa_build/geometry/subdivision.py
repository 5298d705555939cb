"""Catmull-Clark with creased, re-projected boundaries and one-direction strip refinement.

Both keep the strip labelling: every child face's edges 0/2 run along its parent's edges 0/2,
and children are ordered face by face as a 2 x 2 (or 1 x 2) grid ``[bl, br, tr, tl]``.
Old vertices keep their indices; edge points follow (in edge order), then face points.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from occa_build.geometry.curves import Base, BoundaryCurve, project_boundaries
from occa_build.geometry.quadmesh import QuadMesh, edges

STEP_FACTORS = {"catmull_clark": 4, "refine_strips": 2}


def check_face_budget(n_faces: int, steps: Sequence[str], max_faces: int) -> int:
    """Face count after ``steps`` (names in STEP_FACTORS); ValueError if over ``max_faces``."""
    count = int(n_faces)
    for i, step in enumerate(steps):
        if step not in STEP_FACTORS:
            raise ValueError(f"unknown subdivision step {step!r}; expected one of {sorted(STEP_FACTORS)}")
        count *= STEP_FACTORS[step]
        if count > max_faces:
            raise ValueError(
                f"subdivision step {i + 1} ({step}) would make {count:,} faces from {n_faces:,}, "
                f"over the budget of {max_faces:,}; use fewer steps or a coarser base mesh"
            )
    return count


def _edge_lookup(uniq: np.ndarray, n_vertices: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Edge index of each undirected pair (a, b) in the sorted unique edge list."""
    keys = uniq[:, 0] * n_vertices + uniq[:, 1]
    q = np.minimum(a, b) * n_vertices + np.maximum(a, b)
    idx = np.searchsorted(keys, q)
    if np.any(idx >= len(keys)) or np.any(keys[np.minimum(idx, len(keys) - 1)] != q):
        raise ValueError("boundary curve runs along a pair of vertices that is not a mesh edge")
    return idx


def _curve_with_midpoints(
    curve: BoundaryCurve, uniq: np.ndarray, n_vertices: int, new_index: np.ndarray
) -> BoundaryCurve:
    """Loop with each split edge's new vertex inserted (``new_index[e] < 0`` = not split)."""
    v = curve.vertices
    e = _edge_lookup(uniq, n_vertices, v, np.roll(v, -1))
    mids = new_index[e]
    out = np.stack([v, mids], axis=1).reshape(-1)
    return curve.with_vertices(out[out >= 0])


def _sum_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Scatter-add rows of ``values`` (K, 3) into ``n`` bins (bincount per coordinate)."""
    return np.stack([np.bincount(index, values[:, k], minlength=n) for k in range(3)], axis=1)


def catmull_clark(base: Base) -> Base:
    """One Catmull-Clark level; boundary edges are creases, boundary loops re-projected.

    Boundary vertices use the cubic B-spline curve rule ``(6v + v_prev + v_next) / 8``, edge
    points on the boundary are chord midpoints; afterwards every curve's vertices are put back
    on the exact curve (circles keep their radius to rounding). Fixed vertices that are not on
    a boundary, and polyline corners, do not move.
    """
    mesh = base.mesh
    v, f = mesh.vertices, mesh.faces
    nv, nf = len(v), len(f)
    uniq, inv = edges(f)
    ne = len(uniq)
    counts = np.bincount(inv, minlength=ne)
    if counts.max(initial=0) > 2:
        raise ValueError("Catmull-Clark needs a manifold mesh (an edge has more than two faces)")

    face_pt = v[f].mean(axis=1)
    face_of_he = np.repeat(np.arange(nf), 4)
    face_sum = _sum_rows(inv, face_pt[face_of_he], ne)
    mid = 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])
    bnd_edge = counts == 1
    edge_pt = np.where(bnd_edge[:, None], mid, 0.5 * mid + 0.25 * face_sum / np.maximum(counts, 1)[:, None])

    n_face = np.bincount(f.reshape(-1), minlength=nv).astype(np.float64)
    q = _sum_rows(f.reshape(-1), face_pt[face_of_he], nv) / np.maximum(n_face, 1)[:, None]
    ends = uniq.reshape(-1)
    n_edge = np.bincount(ends, minlength=nv).astype(np.float64)
    r = _sum_rows(ends, np.repeat(mid, 2, axis=0), nv) / np.maximum(n_edge, 1)[:, None]
    nn = np.maximum(n_face, 1)[:, None]
    vert_pt = (q + 2.0 * r + (nn - 3.0) * v) / nn

    be = uniq[bnd_edge]
    n_bnd = np.bincount(be.reshape(-1), minlength=nv)
    nbr_sum = _sum_rows(be.reshape(-1), v[be[:, ::-1].reshape(-1)], nv)
    crease = n_bnd == 2
    vert_pt[crease] = (6.0 * v[crease] + nbr_sum[crease]) / 8.0
    pinned = (n_bnd > 2) | (mesh.fixed & (n_bnd == 0))
    for c in base.curves:
        pinned[c.corners] = True
    vert_pt[pinned] = v[pinned]

    e_of = inv.reshape(nf, 4) + nv
    fp = np.arange(nf) + nv + ne
    c0, c1, c2, c3 = f.T
    e0, e1, e2, e3 = e_of.T
    children = np.stack(
        [
            np.stack([c0, e0, fp, e3], 1),
            np.stack([e0, c1, e1, fp], 1),
            np.stack([fp, e1, c2, e2], 1),
            np.stack([e3, fp, e2, c3], 1),
        ],
        axis=1,
    ).reshape(-1, 4)
    new_v = np.concatenate([vert_pt, edge_pt, face_pt])
    fixed = np.concatenate(
        [mesh.fixed, bnd_edge & mesh.fixed[uniq[:, 0]] & mesh.fixed[uniq[:, 1]], np.zeros(nf, bool)]
    )
    new_index = np.arange(ne) + nv
    curves = tuple(_curve_with_midpoints(c, uniq, nv, new_index) for c in base.curves)
    new_v = project_boundaries(new_v, curves)
    return Base(QuadMesh(new_v, children, _fix_curves(fixed, curves)), curves)


def refine_strips(base: Base) -> Base:
    """Split every quad in two across its edges 0 and 2 (Kangaroo's Refine Strips).

    Strips crossing edges 0/2 are doubled (8 x 4 quads per branch -> 16 x 4); new vertices are
    edge midpoints, those on boundary curves put back on the exact curve. Raises ValueError if
    an edge is edge 0/2 of one face and 1/3 of its neighbour (strip families inconsistent).
    """
    mesh = base.mesh
    v, f = mesh.vertices, mesh.faces
    nv, nf = len(v), len(f)
    uniq, inv = edges(f)
    ne = len(uniq)
    split_he = np.tile(np.array([True, False, True, False]), nf)
    n_split = np.bincount(inv[split_he], minlength=ne)
    n_keep = np.bincount(inv[~split_he], minlength=ne)
    clash = np.flatnonzero((n_split > 0) & (n_keep > 0))
    if clash.size:
        a, b = uniq[clash[0]].tolist()
        raise ValueError(
            f"edge {a}-{b} is edge 0/2 of one face and 1/3 of the other: strip directions are not "
            "consistent, so one-direction refinement is undefined"
        )
    is_split = n_split > 0
    new_index = np.full(ne, -1, np.int64)
    new_index[is_split] = nv + np.arange(int(is_split.sum()))
    mid = 0.5 * (v[uniq[is_split, 0]] + v[uniq[is_split, 1]])
    counts = n_split + n_keep
    fixed_mid = (counts[is_split] == 1) & mesh.fixed[uniq[is_split, 0]] & mesh.fixed[uniq[is_split, 1]]

    e_of = inv.reshape(nf, 4)
    m0, m2 = new_index[e_of[:, 0]], new_index[e_of[:, 2]]
    c0, c1, c2, c3 = f.T
    children = np.stack([np.stack([c0, m0, m2, c3], 1), np.stack([m0, c1, c2, m2], 1)], axis=1).reshape(-1, 4)
    new_v = np.concatenate([v, mid])
    curves = tuple(_curve_with_midpoints(c, uniq, nv, new_index) for c in base.curves)
    new_v = project_boundaries(new_v, curves)
    return Base(QuadMesh(new_v, children, _fix_curves(np.concatenate([mesh.fixed, fixed_mid]), curves)), curves)


def _fix_curves(fixed: np.ndarray, curves: tuple[BoundaryCurve, ...]) -> np.ndarray:
    """Every vertex on a fixed curve is fixed (also curves inside the surface, e.g. hoops)."""
    out = fixed.copy()
    for c in curves:
        out[c.vertices] = True
    return out


def subdivide(base: Base, steps: Sequence[str], max_faces: int | None = None) -> Base:
    """Apply named steps in order, checking the face budget first when given."""
    if max_faces is not None:
        check_face_budget(base.mesh.n_faces, steps, max_faces)
    ops = {"catmull_clark": catmull_clark, "refine_strips": refine_strips}
    for step in steps:
        if step not in ops:
            raise ValueError(f"unknown subdivision step {step!r}; expected one of {sorted(ops)}")
        base = ops[step](base)
    return base
