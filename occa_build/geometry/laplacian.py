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
    keys = np.unique(np.concatenate([i * n + j, j * n + i, diag * n + diag]))
    rows = keys // n
    cols = keys % n
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]).astype(np.int64)
    return LaplacianPattern(
        n_vertices=n,
        triangles=tri,
        indptr=indptr,
        indices=cols.astype(np.int64),
        rows=rows,
        slot_edges=np.searchsorted(keys, np.concatenate([i * n + j, j * n + i, i * n + i, j * n + j])),
        diagonal=np.searchsorted(keys, diag * n + diag),
    )


def corner_cotangents(vertices: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cotangent at each triangle corner (T, 3) and each triangle's doubled area (T,)."""
    p = vertices[tri]
    e0 = p[:, 2] - p[:, 1]
    e1 = p[:, 0] - p[:, 2]
    e2 = p[:, 1] - p[:, 0]
    cross = np.cross(e2, -e1)
    dbl = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    safe = np.maximum(dbl, 1e-300)
    cot = np.stack(
        [
            -np.einsum("ij,ij->i", e2, e1) / safe,
            -np.einsum("ij,ij->i", e0, e2) / safe,
            -np.einsum("ij,ij->i", e1, e0) / safe,
        ],
        axis=1,
    )
    return cot, dbl


def cotan_laplacian(pattern: LaplacianPattern, vertices: np.ndarray) -> sp.csr_matrix:
    """Positive semi-definite cotan Laplacian of the current positions on ``pattern``."""
    cot, _ = corner_cotangents(vertices, pattern.triangles)
    w = 0.25 * cot.reshape(-1)
    nnz = len(pattern.indices)
    data = np.bincount(pattern.slot_edges, np.concatenate([-w, -w, w, w]), minlength=nnz)
    return sp.csr_matrix((data, pattern.indices, pattern.indptr), shape=(pattern.n_vertices,) * 2)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Barycentric area per vertex: a third of each adjacent triangle, both splits averaged."""
    tri = quad_triangles(faces)
    _, dbl = corner_cotangents(vertices, tri)
    return np.bincount(tri.reshape(-1), np.repeat(dbl / 12.0, 3), minlength=len(vertices))


def face_vector_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) vector area of each quad, half the cross product of its diagonals."""
    p = vertices[faces]
    return 0.5 * np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals from the quads' vector areas."""
    fa = face_vector_areas(vertices, faces)
    idx = faces.reshape(-1)
    rep = np.repeat(fa, 4, axis=0)
    n = np.stack([np.bincount(idx, rep[:, k], minlength=len(vertices)) for k in range(3)], axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


def mesh_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Area of the quads, each the average of its two triangulations."""
    _, dbl = corner_cotangents(vertices, quad_triangles(faces))
    return float(dbl.sum() / 4.0)


def mean_curvature(
    L: sp.csr_matrix, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None = None
) -> np.ndarray:
    """Signed mean curvature per vertex, ``n . (L x) / (2 A)`` (meaningless on fixed vertices)."""
    n = vertex_normals(vertices, faces) if normals is None else normals
    lx = L @ vertices
    return np.einsum("ij,ij->i", n, lx) / (2.0 * np.maximum(vertex_areas(vertices, faces), 1e-300))
