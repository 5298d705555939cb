"""Unroll a chain of quads (a strip, a segment, a lap tab) as a chain of rigid triangles.

Each quad is laid out in its own frame from its exact 3D edge lengths (entry rung centred on
the x axis, both triangles on its left so nothing is mirrored), then the frames are chained:
quad ``k+1``'s entry rung goes onto quad ``k``'s exit rung, midpoint on midpoint, direction on
direction. For one-quad-wide strips this development is exact (every triangle edge keeps its
3D length); where consecutive quads lie on different layers (a tab joining its body) the
rungs differ slightly and are centred on each other. Points travel between the plane and the
layer through barycentric coordinates in the same triangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from occa_build.fabrication.layers import TRI_CORNERS


@dataclass(frozen=True)
class Unfolded:
    """A developed chain: per quad its face, exit edge, layer offset and corners in 3D and 2D."""

    faces: np.ndarray
    exits: np.ndarray
    offsets: np.ndarray
    tab: np.ndarray
    diag: np.ndarray
    corners3d: np.ndarray
    corners2d: np.ndarray

    @property
    def n_cells(self) -> int:
        return len(self.faces)

    def _tri_index(self) -> np.ndarray:
        return TRI_CORNERS[self.diag]

    @property
    def triangles2d(self) -> np.ndarray:
        """(2m, 3, 2) triangles, cell by cell, in TRI_CORNERS order (counter-clockwise)."""
        r = np.arange(self.n_cells)[:, None, None]
        return self.corners2d[r, self._tri_index()].reshape(-1, 3, 2)

    @property
    def triangles3d(self) -> np.ndarray:
        """(2m, 3, 3) the same triangles on their layers."""
        r = np.arange(self.n_cells)[:, None, None]
        return self.corners3d[r, self._tri_index()].reshape(-1, 3, 3)

    def to_2d(self, cell: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Plane points of barycentric ``bary`` (K, 3) in triangle ``tri`` (0/1) of ``cell``."""
        t = self.triangles2d[2 * np.asarray(cell) + np.asarray(tri)]
        return np.einsum("kj,kjd->kd", bary, t)

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle index (K,) holding each plane point and its barycentrics (K, 3)."""
        t = self.triangles2d
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        v0, v1 = b - a, c - a
        den = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
        d = points[:, None, :] - a[None]
        u = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / den
        w = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / den
        bary = np.stack([1.0 - u - w, u, w], axis=-1)
        k = np.argmax(bary.min(axis=-1), axis=1)
        return k, bary[np.arange(len(points)), k]

    def to_3d(self, points: np.ndarray) -> np.ndarray:
        """Layer points of plane points (K, 2), through the triangle holding each one."""
        k, bary = self.locate(np.asarray(points, np.float64).reshape(-1, 2))
        return np.einsum("kj,kjd->kd", bary, self.triangles3d[k])

    def roles2d(self) -> dict[str, np.ndarray]:
        """Rung ends of every cell in the plane: L_in, R_in, L_out, R_out (m, 2) each."""
        return _roles(self.corners2d, self.exits)

    def roles3d(self) -> dict[str, np.ndarray]:
        return _roles(self.corners3d, self.exits)


def _roles(q: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
    r = np.arange(len(x))
    return {"R_out": q[r, x % 4], "L_out": q[r, (x + 1) % 4], "L_in": q[r, (x + 2) % 4], "R_in": q[r, (x + 3) % 4]}


def _apex(a: np.ndarray, b: np.ndarray, da: np.ndarray, db: np.ndarray) -> np.ndarray:
    """Point left of a->b at distances ``da`` from a and ``db`` from b."""
    ab = b - a
    c = np.linalg.norm(ab, axis=1)
    u = ab / c[:, None]
    x = (da * da - db * db + c * c) / (2.0 * c)
    y = np.sqrt(np.maximum(da * da - x * x, 0.0))
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    return a + x[:, None] * u + y[:, None] * perp


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=1)


def unfold(vertices: np.ndarray, vnormals: np.ndarray, faces: np.ndarray, diag: np.ndarray,
           cell_faces: np.ndarray, cell_exits: np.ndarray, cell_offsets: np.ndarray,
           cell_tab: np.ndarray | None = None) -> Unfolded:
    """Develop the chain of quads ``cell_faces`` (left through ``cell_exits``) on their layers.

    The result's frame puts the chain's start midpoint -> end midpoint along +x, with the
    bounding box's lower-left corner at the origin.
    """
    cf = np.asarray(cell_faces, np.int64)
    x = np.asarray(cell_exits, np.int64)
    off = np.asarray(cell_offsets, np.float64)
    m = len(cf)
    c = faces[cf]
    p3 = vertices[c] + off[:, None, None] * vnormals[c]
    q = _roles(p3, x)
    w = _dist(q["R_in"], q["L_in"])
    zero = np.zeros(m)
    lin = np.stack([-0.5 * w, zero], axis=1)
    rin = np.stack([0.5 * w, zero], axis=1)
    lr = diag[cf] == x % 2
    rout_a = _apex(lin, rin, _dist(q["L_in"], q["R_out"]), _dist(q["R_in"], q["R_out"]))
    lout_a = _apex(lin, rout_a, _dist(q["L_in"], q["L_out"]), _dist(q["R_out"], q["L_out"]))
    lout_b = _apex(lin, rin, _dist(q["L_in"], q["L_out"]), _dist(q["R_in"], q["L_out"]))
    rout_b = _apex(lout_b, rin, _dist(q["L_out"], q["R_out"]), _dist(q["R_in"], q["R_out"]))
    lout = np.where(lr[:, None], lout_a, lout_b)
    rout = np.where(lr[:, None], rout_a, rout_b)

    z = lambda p: p[:, 0] + 1j * p[:, 1]  # noqa: E731
    mid = 0.5 * (z(lout) + z(rout))
    a = z(rout) - z(lout)
    a = a / np.abs(a)
    big_a = np.concatenate([[1.0 + 0j], np.cumprod(a[:-1])])
    big_b = np.concatenate([[0j], np.cumsum(big_a[:-1] * mid[:-1])])
    local = np.zeros((m, 4), complex)
    r = np.arange(m)
    local[r, x % 4] = z(rout)
    local[r, (x + 1) % 4] = z(lout)
    local[r, (x + 2) % 4] = z(lin)
    local[r, (x + 3) % 4] = z(rin)
    glob = big_a[:, None] * local + big_b[:, None]
    end = big_a[-1] * mid[-1] + big_b[-1]
    if abs(end) > 1e-9:
        glob = glob * (abs(end) / end)
    glob = glob - (glob.real.min() + 1j * glob.imag.min())
    q2 = np.stack([glob.real, glob.imag], axis=-1)
    tab = np.zeros(m, bool) if cell_tab is None else np.asarray(cell_tab, bool)
    return Unfolded(cf, x, off, tab, np.asarray(diag[cf], np.int64), p3, q2)


def rails(unf: Unfolded) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Right and left rail polylines (m + 1, 2) and each point's unit rung direction L->R.

    Rung ``k`` is the exit of cell ``k - 1``; where a tab joins its body on another layer the
    tab's slightly different entry rung is not drawn (the outline follows the body there).
    """
    q = unf.roles2d()
    right = np.concatenate([q["R_in"][:1], q["R_out"]])
    left = np.concatenate([q["L_in"][:1], q["L_out"]])
    u = right - left
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return right, left, u, u


def _inset(pts: np.ndarray, rung: np.ndarray, dist: float, limit: np.ndarray) -> np.ndarray:
    """Move rail points along their rungs by ``dist`` measured perpendicular to the rail (at most ``limit``)."""
    if dist == 0.0:
        return pts
    tang = np.empty_like(pts)
    tang[1:-1] = pts[2:] - pts[:-2]
    tang[0] = pts[1] - pts[0]
    tang[-1] = pts[-1] - pts[-2]
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-300)
    sin = np.abs(tang[:, 0] * rung[:, 1] - tang[:, 1] * rung[:, 0])
    return pts + np.minimum(dist / np.maximum(sin, 0.3), limit)[:, None] * rung


def _inset_rails(unf: Unfolded, gap: float) -> tuple[np.ndarray, np.ndarray]:
    right, left, dr, dl = rails(unf)
    limit = 0.45 * np.linalg.norm(right - left, axis=1)
    return _inset(right, -dr, 0.5 * gap, limit), _inset(left, dl, 0.5 * gap, limit)


def head_rectangles(unf: Unfolded, gap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-rectangle sides (m, 2: short, long) of the outline of each leading run of 1 .. m
    cells, and whether it is a simple counter-clockwise polygon.

    The runs share the whole chain's inset rails, so each differs from :func:`outline` of the
    run alone only at its end rung, which is inset along the chain's tangent there (by at most
    ``gap / 0.6``, the inset's bound, either way).
    """
    right, left = _inset_rails(unf, gap)
    m = unf.n_cells
    runs = [np.concatenate([right[:k + 1], left[k::-1]]) for k in range(1, m + 1)]
    rings = shapely.linearrings(np.concatenate(runs), indices=np.repeat(np.arange(m), [len(r) for r in runs]))
    polys = shapely.polygons(rings)
    ok = shapely.is_valid(polys) & shapely.is_ccw(rings)
    rect = shapely.minimum_rotated_rectangle(polys)
    total, area = 0.5 * shapely.length(rect), shapely.area(rect)
    root = np.sqrt(np.maximum(total * total - 4.0 * area, 0.0))
    return np.stack([0.5 * (total - root), 0.5 * (total + root)], axis=1), ok


def outline(unf: Unfolded, gap: float = 0.0) -> np.ndarray:
    """The part's boundary (N, 2), counter-clockwise: right rail forward, left rail back, each
    moved ``gap / 2`` inward so neighbouring strips of one colour keep ``gap`` between them."""
    right, left = _inset_rails(unf, gap)
    ring = np.concatenate([right, left[::-1]])
    step = np.linalg.norm(ring - np.roll(ring, 1, axis=0), axis=1)
    return ring[step > 1e-9]


def centreline(unf: Unfolded) -> np.ndarray:
    """Rung midpoints (m + 1, 2): entry of the first cell, then every exit."""
    q = unf.roles2d()
    mid_in = 0.5 * (q["L_in"][:1] + q["R_in"][:1])
    return np.concatenate([mid_in, 0.5 * (q["L_out"] + q["R_out"])])


def polygon_problem(ring: np.ndarray) -> str | None:
    """Why the outline is not a simple counter-clockwise polygon, or None."""
    poly = shapely.Polygon(ring)
    if not poly.is_valid:
        return shapely.is_valid_reason(poly)
    if shapely.Polygon(ring).exterior.is_ccw is False:
        return "outline runs clockwise (mirrored)"
    return None


def min_rectangle(ring: np.ndarray) -> tuple[float, float]:
    """Sides (short, long) of the minimum-area rectangle around the points, mm."""
    rect = shapely.MultiPoint(ring).minimum_rotated_rectangle
    xy = np.asarray(rect.exterior.coords)[:4]
    s = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)[:2]
    return float(s.min()), float(s.max())


def fits(sides: tuple[float, float], bay: tuple[float, float]) -> bool:
    """True if a rectangle of ``sides`` (short, long; a part's :func:`min_rectangle`) fits the bay (w, h)
    at some rotation."""
    return sides[0] <= min(bay) + 1e-9 and sides[1] <= max(bay) + 1e-9


def distortion(unf: Unfolded) -> dict[str, float]:
    """Non-planarity, unused-diagonal error, rail geodesic curvature and sagitta of a part."""
    p = unf.corners3d
    d1, d2 = p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]
    cr = np.cross(d1, d2)
    skew = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], cr)) / np.maximum(np.linalg.norm(cr, axis=1), 1e-300)
    other = np.where(unf.diag[:, None] == 0, [1, 3], [0, 2])
    r = np.arange(unf.n_cells)
    l3 = np.linalg.norm(p[r, other[:, 0]] - p[r, other[:, 1]], axis=1)
    q2 = unf.corners2d
    l2 = np.linalg.norm(q2[r, other[:, 0]] - q2[r, other[:, 1]], axis=1)
    q = unf.roles2d()
    body = ~unf.tab
    kappa = max(_max_curvature(np.concatenate([q[k + "_in"][body][:1], q[k + "_out"][body]])) for k in "RL")
    cl = centreline(unf)
    chord = cl[-1] - cl[0]
    cn = np.linalg.norm(chord)
    sag = 0.0 if cn < 1e-9 else float(np.abs((cl - cl[0]) @ np.array([-chord[1], chord[0]]) / cn).max())
    return {
        "nonplanarity_max_mm": float(skew.max(initial=0.0)),
        "unused_diagonal_error_max": float((np.abs(l2 - l3) / l3).max(initial=0.0)),
        "unused_diagonal_error_max_mm": float(np.abs(l2 - l3).max(initial=0.0)),
        "rail_geodesic_curvature_max_per_m": 1000.0 * kappa,
        "sagitta_mm": sag,
        "length_mm": float(np.linalg.norm(np.diff(cl, axis=0), axis=1).sum()),
    }


def _max_curvature(pts: np.ndarray) -> float:
    """Largest |turning angle| / mean adjacent segment length along a polyline, 1/mm."""
    seg = np.diff(pts, axis=0)
    ln = np.linalg.norm(seg, axis=1)
    keep = ln > 1e-6
    seg, ln = seg[keep], ln[keep]
    if len(seg) < 2:
        return 0.0
    ang = np.arctan2(seg[:-1, 0] * seg[1:, 1] - seg[:-1, 1] * seg[1:, 0], np.einsum("ij,ij->i", seg[:-1], seg[1:]))
    return float((np.abs(ang) / (0.5 * (ln[:-1] + ln[1:]))).max())
