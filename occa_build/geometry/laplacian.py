"""Cotangent Laplacian of a quad mesh triangulated along both diagonals, on a fixed pattern.

Each quad (a, b, c, d) counts as the average of its two triangulations {abc, acd} and
{abd, bcd}, so neither diagonal is preferred. ``L`` is positive semi-definite with
``x^T L x / 2 = area`` per coordinate for the identity map, hence ``L @ x`` is the exact
gradient of that averaged area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

_TRI = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 3], [1, 2, 3]])


def quad_triangles(faces: np.ndarray) -> np.ndarray:
    """(4F, 3) triangles of both diagonal splits, each with weight 1/2."""
    return faces[:, _TRI].reshape(-1, 3)


@dataclass(frozen=True)
class LaplacianPattern:
    """CSR structure of the cotan Laplacian and where each triangle corner's weight goes."""

    n_vertices: int
    triangles: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    rows: np.ndarray
    slot_edges: np.ndarray
    diagonal: np.ndarray


def laplacian_pattern(faces: np.ndarray, n_vertices: int) -> LaplacianPattern:
    """Precompute the sparsity of the both-diagonal cotan Laplacian (reused every iteration)."""
    tri = quad_triangles(np.asarray(faces, np.int64))
    i = tri[:, [1, 2, 0]].reshape(-1)
    j = tri[:, [2, 0, 1]].reshape(-1)
    n = n_vertices
    diag = np.arange(n, dtype=np.int64)
    keys, slot = np.unique(np.concatenate([i * n + j, j * n + i, i * n + i, j * n + j, diag * n + diag]),
                           return_inverse=True)
    rows = keys // n
    cols = keys % n
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]).astype(np.int64)
    return LaplacianPattern(
        n_vertices=n,
        triangles=tri,
        indptr=indptr,
        indices=cols.astype(np.int64),
        rows=rows,
        slot_edges=slot[: 4 * len(i)],
        diagonal=slot[4 * len(i):],
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (several times faster than np.cross)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def corner_cotangents(vertices: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cotangent at each triangle corner (T, 3) and each triangle's doubled area (T,)."""
    p0, p1, p2 = (vertices[tri[:, k]] for k in range(3))
    e0 = p2 - p1
    e1 = p0 - p2
    e2 = p1 - p0
    cross = _cross(e1, e2)
    dbl = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    inv = -1.0 / np.maximum(dbl, 1e-300)
    cot = np.empty((len(tri), 3))
    cot[:, 0] = np.einsum("ij,ij->i", e2, e1) * inv
    cot[:, 1] = np.einsum("ij,ij->i", e0, e2) * inv
    cot[:, 2] = np.einsum("ij,ij->i", e1, e0) * inv
    return cot, dbl


def cotan_laplacian(pattern: LaplacianPattern, vertices: np.ndarray, cot: np.ndarray | None = None) -> sp.csr_matrix:
    """Positive semi-definite cotan Laplacian of the current positions on ``pattern``.

    ``cot`` may pass the corner cotangents of ``pattern.triangles`` already computed.
    """
    if cot is None:
        cot, _ = corner_cotangents(vertices, pattern.triangles)
    w = 0.25 * cot.reshape(-1)
    nnz = len(pattern.indices)
    data = np.bincount(pattern.slot_edges, np.concatenate([-w, -w, w, w]), minlength=nnz)
    return sp.csr_matrix((data, pattern.indices, pattern.indptr), shape=(pattern.n_vertices,) * 2)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray, dbl: np.ndarray | None = None) -> np.ndarray:
    """Barycentric area per vertex: a third of each adjacent triangle, both splits averaged.

    ``dbl`` may pass the doubled areas of ``quad_triangles(faces)`` already computed.
    """
    tri = quad_triangles(faces)
    if dbl is None:
        _, dbl = corner_cotangents(vertices, tri)
    return np.bincount(tri.reshape(-1), np.repeat(dbl / 12.0, 3), minlength=len(vertices))


def face_vector_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) vector area of each quad, half the cross product of its diagonals."""
    return 0.5 * _cross(vertices[faces[:, 2]] - vertices[faces[:, 0]], vertices[faces[:, 3]] - vertices[faces[:, 1]])


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, fa: np.ndarray | None = None) -> np.ndarray:
    """Unit area-weighted vertex normals from the quads' vector areas (``fa``, if already computed)."""
    fa = face_vector_areas(vertices, faces) if fa is None else fa
    idx = faces.reshape(-1)
    rep = np.repeat(fa, 4, axis=0)
    n = np.stack([np.bincount(idx, rep[:, k], minlength=len(vertices)) for k in range(3)], axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


def mesh_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Area of the quads, each the average of its two triangulations."""
    p = [vertices[faces[:, k]] for k in range(4)]
    total = 0.0
    for a, b, c in ((0, 1, 2), (0, 2, 3), (0, 1, 3), (1, 2, 3)):
        cross = _cross(p[b] - p[a], p[c] - p[a])
        total += float(np.sqrt(np.einsum("ij,ij->i", cross, cross)).sum())
    return total / 4.0


def mean_curvature(
    L: sp.csr_matrix, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None = None
) -> np.ndarray:
    """Signed mean curvature per vertex, ``n . (L x) / (2 A)`` (meaningless on fixed vertices)."""
    n = vertex_normals(vertices, faces) if normals is None else normals
    lx = L @ vertices
    return np.einsum("ij,ij->i", n, lx) / (2.0 * np.maximum(vertex_areas(vertices, faces), 1e-300))
