"""Double layer: offset surfaces along vertex normals, one diagonal per quad, rays onto layers.

The inner (black) layer is the surface moved by ``-t/2`` along the vertex normals, the outer
(white) by ``+t/2``; lap tabs sit one more thickness out (``-3t/2`` / ``+3t/2``), on the side
away from the other colour. Every quad is split along its shorter mid-surface diagonal, the
same split on every layer, so rivet points and unrolled triangles agree.
"""

from __future__ import annotations

import numpy as np

from occa_build.geometry.laplacian import vertex_normals

TRI_CORNERS = np.array([[[0, 1, 2], [0, 2, 3]], [[0, 1, 3], [1, 2, 3]]])
LAYER_SIDE = {"inner": -1.0, "outer": 1.0}


def layer_offset(colour: str, thickness: float, tab: bool = False) -> float:
    """Signed normal offset of a colour's body (``t/2``) or lap tab (``3t/2``) layer, mm."""
    return LAYER_SIDE[colour] * thickness * (1.5 if tab else 0.5)


def normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Offset directions: unit vertex normals lengthened by 1 / mean cos(angle to the adjacent
    quad normals), so a quad's plane moves by about the offset distance, not less, where the
    mesh is coarse and curved (exact on a cylinder). Lengths are capped at 2."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    n = vertex_normals(v, f)
    cos = np.einsum("fk,fck->fc", face_normals(v, f), n[f])
    mean = np.bincount(f.reshape(-1), cos.reshape(-1), minlength=len(v)) / np.maximum(
        np.bincount(f.reshape(-1), minlength=len(v)), 1
    )
    return n / np.clip(mean, 0.5, 1.0)[:, None]


def offset_vertices(vertices: np.ndarray, vnormals: np.ndarray, offset: float) -> np.ndarray:
    """The surface moved ``offset`` mm along the vertex normals."""
    return vertices + offset * vnormals


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit quad normals (cross product of the diagonals): the rivet axes."""
    p = vertices[faces]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def face_diagonals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) 0 to split along corners 0-2, 1 along 1-3: the shorter diagonal (ties: 0-2)."""
    p = vertices[faces]
    d02 = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    d13 = np.linalg.norm(p[:, 3] - p[:, 1], axis=1)
    return (d13 < d02 * (1.0 - 1e-12)).astype(np.int64)


def face_triangles(faces: np.ndarray, diag: np.ndarray) -> np.ndarray:
    """(F, 2, 3) vertex indices of each quad's two triangles, counter-clockwise."""
    return faces[np.arange(len(faces))[:, None, None], TRI_CORNERS[diag]]


def ray_quad(
    tri_points: np.ndarray, origins: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where lines ``origin + s dir`` meet each query's quad, given as two triangles (R, 2, 3, 3).

    Returns (points (R, 3), triangle 0/1 (R,), barycentrics (R, 3), s (R,)); the triangle whose
    barycentrics are least negative wins, so a hit on the shared diagonal is well defined.
    """
    a, b, c = tri_points[:, :, 0], tri_points[:, :, 1], tri_points[:, :, 2]
    e1, e2 = b - a, c - a
    d = dirs[:, None, :]
    pv = np.cross(d, e2)
    det = np.einsum("rtk,rtk->rt", e1, pv)
    safe = np.where(np.abs(det) > 1e-300, det, 1e-300)
    tv = origins[:, None, :] - a
    u = np.einsum("rtk,rtk->rt", tv, pv) / safe
    qv = np.cross(tv, e1)
    w = np.einsum("rtk,rtk->rt", d.repeat(2, axis=1), qv) / safe
    s = np.einsum("rtk,rtk->rt", e2, qv) / safe
    bary = np.stack([1.0 - u - w, u, w], axis=-1)
    score = np.where(np.abs(det) > 1e-300, bary.min(axis=-1), -np.inf)
    k = np.argmax(score, axis=1)
    r = np.arange(len(origins))
    bk = bary[r, k]
    pts = np.einsum("rj,rjk->rk", bk, tri_points[r, k])
    return pts, k, bk, s[r, k]
