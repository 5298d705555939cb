"""Form-finding: true area minimisation with the boundary fixed, and zero-length springs.

``relax_minimal`` is a damped Pinkall-Polthier iteration: each step solves one sparse SPD system
``(K + mu M) d = -grad A`` (``K`` the cotan Laplacian, ``M`` vertex areas), a descent direction
for the true area, accepted only if it lowers the area and changes no face's projected area by
more than a bounded factor, so it folds none (``mu`` is raised until it does and lowered after
easy steps; it starts at zero, the plain Pinkall-Polthier step). It first moves all
coordinates, following the area-decreasing path into the nearest minimum; then only along
vertex normals, with a tangential fairing move that keeps quads even for strips -- the
discrete area alone degenerates quads tangentially. The fairing moves only
regular (valence 4) vertices: at a pole the two strip families are not defined. At the fixed
point the normal component of the area gradient is zero: a discrete minimal surface.

Curvature is reported scale-free as ``|H| * L`` with ``H`` the mean curvature (mean of the
principal curvatures) and ``L = sqrt(area)`` of the current surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from occa_build.geometry.laplacian import (
    LaplacianPattern,
    corner_cotangents,
    cotan_laplacian,
    face_vector_areas,
    laplacian_pattern,
    mesh_area,
    vertex_areas,
    vertex_normals,
)
from occa_build.geometry.quadmesh import QuadMesh, edges
from occa_build.geometry.quality import quad_planarity, strip_width_variation

CATENOID_CRITICAL_RATIO = 1.3254868387


class SurfaceCollapseError(ValueError):
    """The film pinched during relaxation: faces collapsed or folded, no minimal surface there."""


@dataclass(frozen=True)
class RelaxInfo:
    """Outcome of a relaxation; curvatures are ``|H| * sqrt(area)`` over free vertices."""

    area: float
    max_curvature: float
    rms_curvature: float
    length_scale: float
    iterations: int
    converged: bool
    residuals: tuple[float, ...]
    displacement: np.ndarray
    planarity: np.ndarray
    strip_width_variation: tuple[float, float]
    method: str

    @property
    def max_planarity(self) -> float:
        return float(self.planarity.max(initial=0.0))

    def summary(self) -> dict:
        """Plain JSON-able numbers (no per-vertex arrays)."""
        return {
            "method": self.method,
            "area": self.area,
            "max_curvature": self.max_curvature,
            "rms_curvature": self.rms_curvature,
            "length_scale": self.length_scale,
            "iterations": self.iterations,
            "converged": self.converged,
            "max_displacement": float(self.displacement.max(initial=0.0)),
            "max_planarity": self.max_planarity,
            "mean_planarity": float(self.planarity.mean()) if self.planarity.size else 0.0,
            "strip_width_variation": list(self.strip_width_variation),
        }


def _edge_families(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges and their strip family (0: edges 0/2, 1: edges 1/3) from the first face using them."""
    e, inv = edges(faces)
    fam = np.zeros(len(e), np.int64)
    fam[inv[::-1]] = (np.arange(len(inv)) % 2)[::-1]
    return e, fam


def _fairing_move(x: np.ndarray, e: np.ndarray, fam: np.ndarray) -> np.ndarray:
    """Per vertex, the move that evens the lengths of its edges within each strip family.

    Each edge pushes its endpoints along itself by its length's deviation from the mean of that
    vertex's edges of the same family, averaged per family: on a symmetric star (equal lengths)
    it is exactly zero, so unlike the umbrella operator it does not drift towards curvature.
    """
    n = len(x)
    vec = x[e[:, 1]] - x[e[:, 0]]
    length = np.linalg.norm(vec, axis=1)
    unit = vec / np.maximum(length, 1e-300)[:, None]
    ends = np.concatenate([e[:, 0], e[:, 1]])
    slot = 2 * ends + np.concatenate([fam, fam])
    ll = np.concatenate([length, length])
    cnt = np.bincount(slot, minlength=2 * n)
    mean = np.bincount(slot, ll, minlength=2 * n) / np.maximum(cnt, 1)
    dirs = np.concatenate([unit, -unit])
    mag = (ll - mean[slot]) / np.maximum(cnt[slot], 1)
    f = dirs * mag[:, None]
    return np.stack([np.bincount(ends, f[:, k], minlength=n) for k in range(3)], axis=1)


def _curvature(
    L: sp.csr_matrix, x: np.ndarray, faces: np.ndarray, free: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray]:
    """Free-vertex |H| * sqrt(area), sqrt(area) and vertex normals."""
    normals = vertex_normals(x, faces)
    lx = L @ x
    h = np.einsum("ij,ij->i", normals, lx) / (2.0 * np.maximum(vertex_areas(x, faces), 1e-300))
    scale = np.sqrt(mesh_area(x, faces))
    return np.abs(h[free]) * scale, scale, normals


def _vertex_edge_length(x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Mean length of the edges at each vertex (the local mesh size)."""
    length = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    n = len(x)
    total = np.bincount(e[:, 0], length, n) + np.bincount(e[:, 1], length, n)
    return total / np.maximum(np.bincount(e.reshape(-1), minlength=n), 1)


def _collapse_error(x: np.ndarray, faces: np.ndarray, bad: np.ndarray, iteration: int, why: str) -> SurfaceCollapseError:
    """The exception explaining a pinch: what happened, where, and what to change."""
    f = int(np.flatnonzero(bad)[0])
    where = x[faces[f]].mean(axis=0)
    return SurfaceCollapseError(
        f"the film pinched during relaxation (iteration {iteration}): {why} ({int(bad.sum())} faces, "
        f"e.g. face {f} near ({where[0]:.4g}, {where[1]:.4g}, {where[2]:.4g})). The area kept falling "
        "by shrinking part of the surface to nothing, so no stable soap film spans these boundaries "
        "with this topology: they are too far apart for their size (two coaxial rings of radius R "
        f"hold a catenoid only for separation < {CATENOID_CRITICAL_RATIO:.4f} R; a pipe leg of "
        "radius r holds only if it is not much longer than r). Move the boundary rings closer, make "
        "them larger, or shorten the branches / enlarge the pipe radius."
    )


@dataclass(frozen=True)
class _FreeBlock:
    """Where the free-vertex block of the Laplacian pattern sits, computed once per relaxation."""

    idx: np.ndarray
    take: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    diagonal: np.ndarray

    @classmethod
    def of(cls, pattern: LaplacianPattern, free: np.ndarray) -> "_FreeBlock":
        idx = np.flatnonzero(free)
        remap = np.full(pattern.n_vertices, -1, np.int64)
        remap[idx] = np.arange(len(idx))
        keep = free[pattern.rows] & free[pattern.indices]
        take = np.flatnonzero(keep)
        counts = np.bincount(remap[pattern.rows[take]], minlength=len(idx))
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        position = np.full(len(pattern.indices), -1, np.int64)
        position[take] = np.arange(len(take))
        return cls(idx, take, remap[pattern.indices[take]], indptr, position[pattern.diagonal[idx]])

    def matrix(self, data: np.ndarray, shift: np.ndarray) -> sp.csc_matrix:
        """The symmetric free block of a pattern matrix with ``data``, plus ``diag(shift)``."""
        block = data[self.take]
        block[self.diagonal] += shift
        n = len(self.idx)
        return sp.csc_matrix((block, self.indices, self.indptr), shape=(n, n))


@dataclass
class _State:
    """Per-iteration quantities of the current positions."""

    x: np.ndarray
    L: sp.csr_matrix
    gradient: np.ndarray
    normals: np.ndarray
    face_areas: np.ndarray
    vertex_areas: np.ndarray
    area: float
    residual: float


def _state(x: np.ndarray, faces: np.ndarray, free: np.ndarray, pattern: LaplacianPattern) -> _State:
    """Cotan Laplacian, area gradient ``L x``, normals and max |H| * L of ``x``, from one cotangent pass."""
    cot, dbl = corner_cotangents(x, pattern.triangles)
    L = cotan_laplacian(pattern, x, cot)
    va = vertex_areas(x, faces, dbl)
    area = float(dbl.sum() / 4.0)
    fa = face_vector_areas(x, faces)
    normals = vertex_normals(x, faces, fa)
    gradient = L @ x
    h = np.abs(np.einsum("ij,ij->i", normals, gradient) / (2.0 * np.maximum(va, 1e-300)))[free] * np.sqrt(area)
    return _State(x, L, gradient, normals, fa, va, area, float(h.max(initial=0.0)))


def _damped_step(
    st: _State, faces: np.ndarray, block: _FreeBlock, pattern: LaplacianPattern, full: bool, mu: float,
    mu_floor: float, step_limit: float,
) -> tuple[np.ndarray, float]:
    """Accepted positions and damping after one Levenberg-Marquardt-damped Pinkall-Polthier step.

    Solves ``(K + mu M) d = -grad`` with ``K`` the cotan Laplacian (``full``) or its restriction
    to vertex normals, ``M`` the vertex areas. ``mu`` grows until the step changes no face's
    projected vector area by more than a factor ``exp(step_limit)`` (so it folds none) and
    lowers the true area (Armijo); it shrinks again after easy steps, so near the minimum this
    is the undamped Pinkall-Polthier iteration. The limit is on face distortion, not on
    distance, so it does not tighten as the mesh is refined. Returns ``(None, mu)`` when no
    damping gives such a step.
    """
    idx = block.idx
    x = st.x
    va = st.vertex_areas[idx]
    data = st.L.data if full else \
        st.L.data * np.einsum("ij,ij->i", st.normals[pattern.rows], st.normals[pattern.indices])
    inv_area2 = 1.0 / np.maximum(np.einsum("ij,ij->i", st.face_areas, st.face_areas), 1e-300)
    rhs = -st.gradient[idx] if full else -np.einsum("ij,ij->i", st.normals, st.gradient)[idx]
    while mu < 1e12 * mu_floor:
        sol = spla.spsolve(block.matrix(data, mu * va), rhs, permc_spec="MMD_AT_PLUS_A")
        d = np.zeros_like(x)
        d[idx] = sol if full else sol[:, None] * st.normals[idx]
        cand = x + d
        ratio = np.einsum("ij,ij->i", face_vector_areas(cand, faces), st.face_areas) * inv_area2
        reach = float(np.abs(np.log(np.maximum(ratio, 1e-300))).max()) if ratio.min() > 0 else np.inf
        if reach <= step_limit:
            if mesh_area(cand, faces) <= st.area + 1e-4 * float(np.sum(st.gradient * d)):
                mu = mu / 3.0 if reach < 0.5 * step_limit else mu
                return cand, (0.0 if mu < mu_floor else mu)
        mu = max(4.0 * mu, mu_floor)
    return None, mu


def _faired(x: np.ndarray, faces: np.ndarray, movable: np.ndarray, fair: tuple[np.ndarray, np.ndarray],
            weight: float) -> np.ndarray:
    """Positions after one tangential fairing move of the ``movable`` vertices (halved while it would fold a face)."""
    n = vertex_normals(x, faces)
    d = _fairing_move(x, *fair)
    d -= np.einsum("ij,ij->i", d, n)[:, None] * n
    d = weight * np.where(movable[:, None], d, 0.0)
    ref = face_vector_areas(x, faces)
    for _ in range(8):
        cand = x + d
        if not np.any(np.einsum("ij,ij->i", face_vector_areas(cand, faces), ref) <= 0):
            return cand
        d = 0.5 * d
    return x


def relax_minimal(
    mesh: QuadMesh,
    tol: float = 1e-6,
    max_iterations: int = 400,
    tangential_weight: float = 0.5,
    tangential_iterations: int | None = None,
    collapse_ratio: float = 0.02,
    harmonic: bool = False,
    step_limit: float = 0.5,
    switch: float = 1e-3,
) -> tuple[np.ndarray, RelaxInfo]:
    """Area-minimising relaxation with ``mesh.fixed`` held; stops when max |H| * L < ``tol``.

    Phase 1 takes damped full-position Pinkall-Polthier steps (preconditioned descent on the
    true area, no face's projected area changing by more than a factor ``exp(step_limit)``) so
    the surface follows the area-decreasing path from the input instead of jumping past a local minimum.
    Once an iteration lowers the area by less than ``switch`` (relative), phase 2 moves only
    along vertex normals (damped, same acceptance tests) and evens the quads by a tangential
    fairing move of ``tangential_weight`` (for at most ``tangential_iterations`` iterations;
    0 disables it); its fixed point has zero normal area gradient. ``harmonic=True`` stays in
    phase 1. Raises SurfaceCollapseError when a face shrinks below ``collapse_ratio`` of its
    input area or no step can lower the area without folding faces (no film spans the
    boundary), ValueError when nothing is fixed or a face has zero area.
    """
    free = ~mesh.fixed
    if free.all():
        raise ValueError("relaxation needs fixed boundary vertices; nothing is fixed")
    faces = mesh.faces
    x0 = mesh.vertices
    pattern = laplacian_pattern(faces, len(x0))
    block = _FreeBlock.of(pattern, free)
    fairable = free & (np.bincount(faces.reshape(-1), minlength=len(x0)) == 4)
    edge_list, family = _edge_families(faces)
    area0 = np.linalg.norm(face_vector_areas(x0, faces), axis=1)
    if np.any(area0 <= 0):
        raise ValueError(f"face {int(np.argmin(area0))} has zero area in the input mesh")
    mu_floor = 1e-9 / float(np.median(_vertex_edge_length(x0, edge_list))) ** 2
    mu = 0.0
    fair_left = max_iterations if tangential_iterations is None else tangential_iterations
    st = _state(x0.copy(), faces, free, pattern)
    residuals = [st.residual]
    full, converged, it = True, False, 0
    while True:
        if st.residual < tol:
            converged = True
            break
        if it >= max_iterations:
            break
        it += 1
        x, mu = _damped_step(st, faces, block, pattern, full, mu, mu_floor, step_limit)
        if x is None:
            worst = np.linalg.norm(st.face_areas, axis=1) / area0
            raise _collapse_error(st.x, faces, worst <= worst.min(), it, "no step lowers the area without folding faces")
        if not full and tangential_weight > 0 and fair_left > 0:
            x = _faired(x, faces, fairable, (edge_list, family), tangential_weight)
            fair_left -= 1
        shrunk = np.linalg.norm(face_vector_areas(x, faces), axis=1) < collapse_ratio * area0
        if shrunk.any():
            raise _collapse_error(x, faces, shrunk, it, f"faces shrank below {collapse_ratio:g} of their area")
        previous = st.area
        st = _state(x, faces, free, pattern)
        residuals.append(st.residual)
        if full and not harmonic and previous - st.area < switch * st.area:
            full = False
    return st.x, _info(st.x, x0, faces, free, residuals, it, converged, "minimal", pattern)


def _info(
    x: np.ndarray, x0: np.ndarray, faces: np.ndarray, free: np.ndarray, residuals: list[float],
    iterations: int, converged: bool, method: str, pattern: LaplacianPattern | None = None,
) -> RelaxInfo:
    """Collect the RelaxInfo of final positions ``x``."""
    pattern = laplacian_pattern(faces, len(x)) if pattern is None else pattern
    L = cotan_laplacian(pattern, x)
    h, scale, _ = _curvature(L, x, faces, free)
    return RelaxInfo(
        area=mesh_area(x, faces),
        max_curvature=float(h.max(initial=0.0)),
        rms_curvature=float(np.sqrt(np.mean(h**2))) if h.size else 0.0,
        length_scale=float(scale),
        iterations=iterations,
        converged=converged,
        residuals=tuple(residuals),
        displacement=np.linalg.norm(x - x0, axis=1),
        planarity=quad_planarity(x, faces),
        strip_width_variation=strip_width_variation(x, faces),
        method=method,
    )


def relax_springs(mesh: QuadMesh, stiffness_ratio: float = 1.0) -> tuple[np.ndarray, RelaxInfo]:
    """Equilibrium of zero-length springs on every quad edge (Kangaroo's Length goal, rest 0).

    For comparison only: this is the uniform-Laplacian (force density) solution, which is a
    minimal surface only on a conformal grid. ``stiffness_ratio`` weights edges 1/3 relative to
    edges 0/2 (Kangaroo warp/weft). Solved exactly in one sparse solve per coordinate.
    """
    free = ~mesh.fixed
    if free.all():
        raise ValueError("spring relaxation needs fixed vertices; nothing is fixed")
    faces = mesh.faces
    he = np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1)
    w = np.tile(np.array([1.0, stiffness_ratio, 1.0, stiffness_ratio]), len(faces))
    a, b = he[..., 0].reshape(-1), he[..., 1].reshape(-1)
    n = mesh.n_vertices
    k = sp.csr_matrix((0.5 * w, (a, b)), shape=(n, n))
    k = k + k.T
    lap = (sp.diags(np.asarray(k.sum(axis=1)).ravel()) - k).tocsr()
    idx, fix = np.flatnonzero(free), np.flatnonzero(~free)
    x = mesh.vertices.copy()
    x[idx] = spla.spsolve(lap[idx][:, idx].tocsc(), -(lap[idx][:, fix] @ x[fix]))
    return x, _info(x, mesh.vertices, faces, free, [], 1, True, "springs")
