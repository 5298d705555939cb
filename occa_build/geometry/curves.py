"""Exact boundary curves carried alongside a quad mesh so refinement keeps boundaries true."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from occa_build.geometry.quadmesh import QuadMesh


@dataclass(frozen=True)
class BoundaryCurve:
    """A closed boundary loop of mesh vertices and the exact curve they must lie on.

    ``kind`` is ``"circle"`` (``centre``, unit ``normal``, ``radius``) or ``"polyline"``
    (closed ``points`` (P, 3); ``corners`` are vertex indices pinned where they are).
    ``vertices`` lists the loop's mesh vertex indices in order.
    """

    kind: str
    vertices: np.ndarray
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    radius: float = 0.0
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    corners: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def __post_init__(self) -> None:
        if self.kind not in ("circle", "polyline"):
            raise ValueError(f"unknown boundary curve kind {self.kind!r}")
        n = np.asarray(self.normal, np.float64)
        object.__setattr__(self, "vertices", np.asarray(self.vertices, np.int64))
        object.__setattr__(self, "centre", np.asarray(self.centre, np.float64))
        object.__setattr__(self, "normal", n / np.linalg.norm(n))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "points", np.asarray(self.points, np.float64).reshape(-1, 3))
        object.__setattr__(self, "corners", np.asarray(self.corners, np.int64))

    def project(self, p: np.ndarray) -> np.ndarray:
        """Closest points on the curve to ``p`` (N, 3) (radial for circles)."""
        if self.kind == "circle":
            d = p - self.centre
            d = d - np.outer(d @ self.normal, self.normal)
            norm = np.linalg.norm(d, axis=1, keepdims=True)
            if np.any(norm < 1e-12 * max(self.radius, 1.0)):
                raise ValueError("a boundary vertex sits on the axis of its circle; cannot project")
            return self.centre + self.radius * d / norm
        return _closest_on_polyline(p, self.points)

    def with_vertices(self, vertices: np.ndarray) -> BoundaryCurve:
        """Same curve, new vertex loop."""
        return BoundaryCurve(
            self.kind, vertices, self.centre, self.normal, self.radius, self.points, self.corners
        )


@dataclass(frozen=True)
class Base:
    """A quad mesh with the exact curves its fixed boundary vertices lie on."""

    mesh: QuadMesh
    curves: tuple[BoundaryCurve, ...] = ()


def _closest_on_polyline(p: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Closest points on the closed polyline ``pts`` to each row of ``p``, in chunks."""
    a = pts
    b = np.roll(pts, -1, axis=0)
    ab = b - a
    ll = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty_like(p)
    for s in range(0, len(p), 4096):
        q = p[s : s + 4096, None, :]
        t = np.clip(np.einsum("nij,ij->ni", q - a, ab) / ll, 0.0, 1.0)
        c = a + t[..., None] * ab
        d = np.einsum("nij,nij->ni", q - c, q - c)
        k = np.argmin(d, axis=1)
        out[s : s + 4096] = c[np.arange(len(k)), k]
    return out


def project_boundaries(vertices: np.ndarray, curves: tuple[BoundaryCurve, ...]) -> np.ndarray:
    """Vertices with every curve's loop put back on its exact curve (corners untouched)."""
    v = vertices.copy()
    for c in curves:
        idx = c.vertices
        if c.corners.size:
            idx = idx[~np.isin(idx, c.corners)]
        if idx.size:
            v[idx] = c.project(v[idx])
    return v


def circle_points(
    centre: np.ndarray, normal: np.ndarray, radius: float, n: int, start: np.ndarray | None = None
) -> np.ndarray:
    """``n`` points counter-clockwise about ``normal`` on a circle, the first towards ``start``."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = perpendicular(normal) if start is None else np.asarray(start, float)
    e1 = e1 - (e1 @ normal) * normal
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    t = 2.0 * np.pi * np.arange(n) / n
    return np.asarray(centre, float) + radius * (np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2))


def perpendicular(u: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to ``u``."""
    u = np.asarray(u, float)
    axis = np.eye(3)[int(np.argmin(np.abs(u)))]
    p = np.cross(u, axis)
    return p / np.linalg.norm(p)
