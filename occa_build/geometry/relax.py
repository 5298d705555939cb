"""Form-finding: true area minimisation with the boundary fixed, and zero-length springs.

``relax_minimal`` alternates (1) a Pinkall-Polthier step restricted to the vertex normals --
minimise the cotan Dirichlet energy of the current surface over normal offsets, one sparse SPD
solve -- which decides where the surface is, with (2) a tangential fairing step (umbrella
displacement projected onto the tangent plane) which decides where the vertices sit on it, so
quads stay even for strips. At the fixed point the normal component of the area gradient is
zero: a discrete minimal surface.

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


def _faults(x: np.ndarray, faces: np.ndarray, min_area: float, ref_normal: np.ndarray) -> np.ndarray:
    """Faces that are tiny (below ``min_area``) or folded against their previous normal."""
    fa = face_vector_areas(x, faces)
    area = np.linalg.norm(fa, axis=1)
    return (area < min_area) | (np.einsum("ij,ij->i", fa, ref_normal) <= 0.0)


def _collapse_error(x: np.ndarray, faces: np.ndarray, bad: np.ndarray, iteration: int) -> SurfaceCollapseError:
    """The exception explaining a pinch: where, and what to change."""
    f = int(np.flatnonzero(bad)[0])
    where = x[faces[f]].mean(axis=0)
    return SurfaceCollapseError(
        f"the film pinched during relaxation (iteration {iteration}): {int(bad.sum())} faces "
        f"collapsed or folded, e.g. face {f} near ({where[0]:.4g}, {where[1]:.4g}, {where[2]:.4g}). "
        "A soap film cannot span these boundaries with this topology: they are too far apart for "
        f"their size (two coaxial rings of radius R hold a catenoid only for separation < "
        f"{CATENOID_CRITICAL_RATIO:.4f} R). Move the boundary rings closer, make them larger, or "
        "shorten the branches / enlarge the pipe radius."
    )


def _safe_move(
    x: np.ndarray, target: np.ndarray, faces: np.ndarray, min_area: float, ref_normal: np.ndarray,
    iteration: int, halvings: int = 6,
) -> np.ndarray:
    """Move towards ``target``, halving the step while faces fold; raise if even tiny steps do."""
    step = target - x
    for _ in range(halvings + 1):
        cand = x + step
        bad = _faults(cand, faces, min_area, ref_normal)
        if not bad.any():
            return cand
        step = 0.5 * step
    raise _collapse_error(cand, faces, bad, iteration)


def _unit_face_normals(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    fa = face_vector_areas(x, faces)
    return fa / np.maximum(np.linalg.norm(fa, axis=1), 1e-300)[:, None]


def _normal_step(
    L: sp.csr_matrix, x: np.ndarray, normals: np.ndarray, free: np.ndarray, pattern: LaplacianPattern
) -> np.ndarray:
    """Normal offsets t minimising the Dirichlet energy of x + t n (fixed vertices t = 0)."""
    rows, cols = pattern.rows, pattern.indices
    data = L.data * np.einsum("ij,ij->i", normals[rows], normals[cols])
    m = sp.csr_matrix((data, cols, pattern.indptr), shape=L.shape)
    idx = np.flatnonzero(free)
    mff = m[idx][:, idx].tocsc()
    rhs = -np.einsum("ij,ij->i", normals, L @ x)[idx]
    t = np.zeros(len(x))
    t[idx] = spla.spsolve(mff, rhs, permc_spec="MMD_AT_PLUS_A")
    return t


def _harmonic_step(L: sp.csr_matrix, x: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Pinkall-Polthier step: positions harmonic in the current surface's metric, boundary held."""
    idx, fix = np.flatnonzero(free), np.flatnonzero(~free)
    lf = L[idx]
    out = x.copy()
    out[idx] = spla.spsolve(lf[:, idx].tocsc(), -(lf[:, fix] @ x[fix]), permc_spec="MMD_AT_PLUS_A")
    return out


def relax_minimal(
    mesh: QuadMesh,
    tol: float = 1e-6,
    max_iterations: int = 200,
    tangential_weight: float = 0.5,
    tangential_iterations: int = 20,
    collapse_ratio: float = 0.02,
    harmonic: bool = False,
) -> tuple[np.ndarray, RelaxInfo]:
    """Area-minimising relaxation with ``mesh.fixed`` held; stops when max |H| * L < ``tol``.

    ``tangential_weight`` in [0, 1] scales the tangential fairing move applied in the first
    ``tangential_iterations`` iterations (0 gives a pure normal Pinkall-Polthier iteration);
    later iterations move along normals only, so the residual converges. Raises SurfaceCollapseError when faces collapse
    or fold (no film spans the boundary), ValueError when nothing is fixed.
    """
    free = ~mesh.fixed
    if free.all():
        raise ValueError("relaxation needs fixed boundary vertices; nothing is fixed")
    faces = mesh.faces
    x0 = mesh.vertices
    x = x0.copy()
    pattern = laplacian_pattern(faces, len(x))
    fair_edges, fair_family = _edge_families(faces)
    fa0 = face_vector_areas(x0, faces)
    ref_area = np.linalg.norm(fa0, axis=1)
    if np.any(ref_area <= 0):
        raise ValueError(f"face {int(np.argmin(ref_area))} has zero area in the input mesh")
    if np.any(ref_area <= 0):
        raise ValueError(f"face {int(np.argmin(ref_area))} has zero area in the input mesh")
    ref_normal = fa0 / ref_area[:, None]
    min_area = collapse_ratio * float(np.median(ref_area))
    residuals: list[float] = []
    converged = False
    it = 0
    while True:
        L = cotan_laplacian(pattern, x)
        h, _, normals = _curvature(L, x, faces, free)
        residuals.append(float(h.max(initial=0.0)))
        if residuals[-1] < tol:
            converged = True
            break
        if it >= max_iterations:
            break
        it += 1
        if harmonic:
            target = _harmonic_step(L, x, free)
        else:
            target = x + _normal_step(L, x, normals, free, pattern)[:, None] * normals
        x = _safe_move(x, target, faces, min_area, ref_normal, it)
        if tangential_weight > 0 and it <= tangential_iterations:
            n = vertex_normals(x, faces)
            d = _fairing_move(x, fair_edges, fair_family)
            d -= np.einsum("ij,ij->i", d, n)[:, None] * n
            x = _safe_move(x, x + tangential_weight * np.where(free[:, None], d, 0.0), faces, min_area, ref_normal, it)
        ref_normal = _unit_face_normals(x, faces)
    return x, _info(x, x0, faces, free, residuals, it, converged, "minimal")


def _info(
    x: np.ndarray, x0: np.ndarray, faces: np.ndarray, free: np.ndarray, residuals: list[float],
    iterations: int, converged: bool, method: str,
) -> RelaxInfo:
    """Collect the RelaxInfo of final positions ``x``."""
    pattern = laplacian_pattern(faces, len(x))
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
