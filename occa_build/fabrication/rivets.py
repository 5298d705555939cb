"""Rivets: one per quad at its centre on the surface along the face normal, plus lap rivets.

A crossing rivet's centre is the mean of the quad's corners moved along the quad normal onto
the quad's two triangles (the mid surface); its axis is the quad normal. It joins the quad's
inner and outer strip. Lap rivets hold a tab onto the quad it overlaps (closure or splice);
they sit on the lapped strip's centre line at ``u = i / (n + 2)`` along the quad, skipping
the centre where the crossing rivet already is.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from occa_build.errors import UserError
from occa_build.fabrication.layers import face_normals, face_triangles, ray_quad
from occa_build.fabrication.strips import StripSet

CROSSING, LAP = 0, 1


class ClearanceError(UserError):
    """A rivet hole is too close to a part edge or to another hole."""


@dataclass(frozen=True)
class Rivets:
    """Rivet centres (R, 3) on the mid surface, unit axes, and which strips/positions they join."""

    centres: np.ndarray
    axes: np.ndarray
    face: np.ndarray
    inner_strip: np.ndarray
    outer_strip: np.ndarray
    inner_position: np.ndarray
    outer_position: np.ndarray
    kind: np.ndarray
    grip: np.ndarray

    def __len__(self) -> int:
        return len(self.centres)

    def concat(self, other: Rivets) -> Rivets:
        """These rivets followed by ``other``."""
        return Rivets(*(np.concatenate([getattr(self, k), getattr(other, k)]) for k in self.__dataclass_fields__))

    def with_grip(self, grip: np.ndarray) -> Rivets:
        """Same rivets with the number of sheets each one clamps."""
        return replace(self, grip=np.asarray(grip, np.int64))


def _project(vertices: np.ndarray, faces: np.ndarray, diag: np.ndarray, face: np.ndarray,
             points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points moved along their quad's normal onto the quad's triangles; returns (points, axes)."""
    axes = face_normals(vertices, faces)[face]
    tri = vertices[face_triangles(faces, diag)[face]]
    hit, _, _, _ = ray_quad(tri, points, axes)
    return hit, axes


def _make(strips: StripSet, face: np.ndarray, centres: np.ndarray, axes: np.ndarray, kind: int) -> Rivets:
    fs, fp = strips.face_strip[face], strips.face_position[face]
    n = len(face)
    return Rivets(centres, axes, face.astype(np.int64), fs[:, 0], fs[:, 1], fp[:, 0], fp[:, 1],
                  np.full(n, kind, np.int64), np.full(n, 2, np.int64))


def crossing_rivets(vertices: np.ndarray, faces: np.ndarray, diag: np.ndarray, strips: StripSet) -> Rivets:
    """One rivet per quad, rivet ``i`` in face ``i``."""
    face = np.arange(len(faces))
    centres, axes = _project(vertices, faces, diag, face, vertices[faces].mean(axis=1))
    return _make(strips, face, centres, axes, CROSSING)


def lap_fractions(n: int) -> np.ndarray:
    """Positions along a lapped quad of ``n`` lap rivets (``n`` even), centre excluded."""
    if n < 0 or n % 2:
        raise UserError(f"lap rivets per tab quad must be an even number >= 0, got {n}")
    u = (np.arange(n + 1) + 1.0) / (n + 2.0)
    return u[np.abs(u - 0.5) > 1e-9]


def lap_rivets(vertices: np.ndarray, faces: np.ndarray, diag: np.ndarray, strips: StripSet,
               lap_faces: np.ndarray, lap_exits: np.ndarray, per_quad: int) -> Rivets:
    """``per_quad`` rivets on the centre line of each lapped quad (given by face and exit edge)."""
    u = lap_fractions(per_quad)
    lap_faces = np.asarray(lap_faces, np.int64)
    lap_exits = np.asarray(lap_exits, np.int64)
    if not len(u) or not len(lap_faces):
        return _make(strips, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), LAP)
    c = faces[lap_faces]
    r = np.arange(len(lap_faces))
    p = vertices
    mid_out = 0.5 * (p[c[r, lap_exits]] + p[c[r, (lap_exits + 1) % 4]])
    mid_in = 0.5 * (p[c[r, (lap_exits + 2) % 4]] + p[c[r, (lap_exits + 3) % 4]])
    pts = (mid_in[:, None, :] * (1.0 - u)[None, :, None] + mid_out[:, None, :] * u[None, :, None]).reshape(-1, 3)
    face = np.repeat(lap_faces, len(u))
    centres, axes = _project(vertices, faces, diag, face, pts)
    return _make(strips, face, centres, axes, LAP)


def _segment_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each point (H, 2) to the closed polyline ``poly`` (N, 2)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("hnk,nk->hn", ap, ab) / np.maximum(np.einsum("nk,nk->n", ab, ab), 1e-300), 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    return np.sqrt(np.einsum("hnk,hnk->hn", d, d)).min(axis=1)


def edge_margins(outline: np.ndarray, holes: np.ndarray, diameters: np.ndarray) -> np.ndarray:
    """Material between each hole's edge and the part edge, mm (negative = hole cuts the edge)."""
    if not len(holes):
        return np.zeros(0)
    return _segment_distance(holes, outline) - 0.5 * diameters


def hole_spacing(holes: np.ndarray, diameters: np.ndarray) -> tuple[float, int, int]:
    """Smallest material bridge between two holes of one part and which holes (inf if < 2)."""
    if len(holes) < 2:
        return float("inf"), -1, -1
    d = np.linalg.norm(holes[:, None] - holes[None], axis=2) - 0.5 * (diameters[:, None] + diameters[None])
    np.fill_diagonal(d, np.inf)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return float(d[i, j]), int(i), int(j)
