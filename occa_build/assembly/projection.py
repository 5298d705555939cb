"""Orthographic views and painter's-algorithm SVG of 3D polygons (no rasteriser, no placeholders).

Polygons are drawn far to near; polygons of one style share a ``<path>`` (at most ``RUN``)
wherever no overlapping polygon of another style must come between them, so a page with
thousands of faces stays cheap to lay out and still looks like the painter's algorithm.
"""

from __future__ import annotations

import base64
import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from markupsafe import Markup, escape
from scipy.spatial import cKDTree

RUN = 400
UNITS = 2000.0


@dataclass(frozen=True)
class View:
    """Screen axes in world coordinates: ``right``, ``up``, and ``toward`` the viewer."""

    right: np.ndarray
    up: np.ndarray
    toward: np.ndarray

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Screen (x right, y up) and depth (larger is nearer) of points (..., 3)."""
        return np.stack([points @ self.right, points @ self.up], axis=-1), points @ self.toward


def view(azimuth: float, elevation: float) -> View:
    """Viewer at ``azimuth`` degrees about +z from +x, ``elevation`` degrees above the horizon."""
    a, e = np.radians(azimuth), np.radians(elevation)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    return View(right, np.cross(toward, right), toward)


def view_from(direction: np.ndarray, elevation: float, fallback: View) -> View:
    """Viewer out along the plan component of ``direction``, raised by ``elevation`` degrees."""
    d = np.asarray(direction, np.float64)
    if np.hypot(d[0], d[1]) < 1e-9 * max(np.linalg.norm(d), 1.0):
        return fallback
    return view(float(np.degrees(np.arctan2(d[1], d[0]))), elevation)


TOP = View(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))


@dataclass(frozen=True)
class Frame:
    """Screen bounds mapped onto the SVG viewBox (y flipped), with its size on paper in mm."""

    lo: np.ndarray
    scale: float
    width: float
    height: float
    width_mm: float
    height_mm: float

    def to_svg(self, xy: np.ndarray) -> np.ndarray:
        s = (xy - self.lo) * self.scale
        return np.stack([s[..., 0], self.height - s[..., 1]], axis=-1)


def frame(xy: np.ndarray, max_mm: tuple[float, float], pad: float = 0.03) -> Frame:
    """Frame around screen points ``xy`` (N, 2) fitting ``max_mm`` (width, height) on paper."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    lo = lo - pad * span
    span = span * (1 + 2 * pad)
    scale = UNITS / float(span.max())
    w, h = float(span[0] * scale), float(span[1] * scale)
    k = min(max_mm[0] / w, max_mm[1] / h)
    return Frame(lo, scale, w, h, w * k, h * k)


@dataclass(frozen=True)
class Style:
    """Fill and stroke of a polygon class (SVG presentation attributes)."""

    fill: str
    stroke: str = "none"
    width: float = 0.0
    dash: str = ""

    def attrs(self) -> str:
        a = f'fill="{self.fill}" stroke="{self.stroke}"'
        if self.stroke != "none":
            a += f' stroke-width="{self.width:g}" stroke-linejoin="round"'
        if self.dash:
            a += f' stroke-dasharray="{self.dash}"'
        return a


def _subpaths(pts: np.ndarray) -> str:
    """``M x y L ... Z`` for each polygon (P, K, 2) in integer viewBox units."""
    q = np.rint(pts).astype(np.int64)
    p, k = q.shape[:2]
    return ("M%d %d" + "L%d %d" * (k - 1) + "Z") * p % tuple(q.reshape(-1).tolist()) if p * k else ""


def batches(boxes: np.ndarray, style: np.ndarray) -> np.ndarray:
    """Batch index of each polygon, given in far-to-near order, for drawing batches in order.

    A polygon goes to the first batch of its style that comes after every earlier polygon
    whose screen box overlaps it (same style may share that batch), so the picture equals
    the painter's algorithm while most polygons of one style share one path element.
    """
    n = len(boxes)
    centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    half = 0.5 * (boxes[:, 2:] - boxes[:, :2])
    reach = 2.0 * float(np.linalg.norm(half, axis=1).max()) if n else 0.0
    pairs = cKDTree(centre).query_pairs(reach, output_type="ndarray") if n > 1 else np.zeros((0, 2), np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    hit = np.all(np.abs(centre[i] - centre[j]) <= half[i] + half[j], axis=1)
    lo, hi = np.minimum(i[hit], j[hit]), np.maximum(i[hit], j[hit])
    order = np.argsort(hi, kind="stable")
    lo, hi = lo[order], hi[order]
    starts = np.searchsorted(hi, np.arange(n + 1)).tolist()
    earlier, styles = lo.tolist(), style.tolist()
    batch = [0] * n
    used = 0
    first_of: dict[int, list[int]] = {}
    for p in range(n):
        sp = styles[p]
        need = max((batch[q] + (styles[q] != sp) for q in earlier[starts[p]:starts[p + 1]]), default=0)
        mine = first_of.setdefault(sp, [])
        at = bisect.bisect_left(mine, need)
        if at < len(mine):
            k = mine[at]
        else:
            k = max(need, used)
            used = k + 1
            mine.append(k)
        batch[p] = k
    return np.array(batch, np.int64)


def polygons_svg(polys: np.ndarray, order_depth: np.ndarray, style_index: np.ndarray,
                 styles: Sequence[Style], view_: View, fr: Frame) -> list[str]:
    """Path elements for 3D polygons (P, K, 3) drawn far to near, batched by style where order allows."""
    if not len(polys):
        return []
    xy, _ = view_.project(polys)
    svg = fr.to_svg(xy)
    order = np.lexsort((np.arange(len(polys)), order_depth))
    svg, st = svg[order], style_index[order]
    boxes = np.concatenate([svg.min(axis=1), svg.max(axis=1)], axis=1)
    batch = batches(boxes, st)
    out = []
    for b in np.unique(batch):
        members = np.flatnonzero(batch == b)
        for k in range(0, len(members), RUN):
            chunk = members[k:k + RUN]
            out.append(f'<path {styles[int(st[chunk[0]])].attrs()} d="{_subpaths(svg[chunk])}"/>')
    return out


def outline_svg(polys: np.ndarray, style: Style, view_: View, fr: Frame) -> str:
    """One path of polygon outlines (drawn over everything, e.g. dashed x-ray of hidden parts)."""
    if not len(polys):
        return ""
    xy, _ = view_.project(polys)
    return f'<path {style.attrs()} d="{_subpaths(fr.to_svg(xy))}"/>'


def dots_svg(points: np.ndarray, radius: float, fill: str, stroke: str, view_: View, fr: Frame) -> str:
    """Circles at 3D points, as one path of two-arc subpaths."""
    if not len(points):
        return ""
    xy, _ = view_.project(np.asarray(points, np.float64).reshape(-1, 3))
    c = np.rint(fr.to_svg(xy)).astype(np.int64)
    r = int(round(radius))
    d = "".join(f"M{x - r} {y}a{r} {r} 0 1 0 {2 * r} 0a{r} {r} 0 1 0 {-2 * r} 0Z" for x, y in c.tolist())
    return f'<path fill="{fill}" stroke="{stroke}" stroke-width="{max(1, r // 3)}" d="{d}"/>'


def labels_svg(points: np.ndarray, texts: Sequence[str], size: float, view_: View, fr: Frame,
               fill: str = "#000", halo: str = "#fff") -> str:
    """Centred text labels at 3D points, each over a halo so it reads on any background."""
    if not len(texts):
        return ""
    xy, _ = view_.project(np.asarray(points, np.float64).reshape(-1, 3))
    c = np.rint(fr.to_svg(xy)).astype(np.int64)
    out = []
    for (x, y), t in zip(c.tolist(), texts):
        s = escape(t)
        base = f'x="{x}" y="{y + int(size * 0.35)}" font-size="{size:g}" text-anchor="middle" font-family="DejaVu Sans"'
        out.append(f'<text {base} fill="{halo}" stroke="{halo}" stroke-width="{size / 4:g}">{s}</text>')
        out.append(f'<text {base} fill="{fill}">{s}</text>')
    return "".join(out)


def svg_document(fr: Frame, body: Sequence[str], label: str) -> Markup:
    """A standalone SVG sized in mm on paper, as an ``<img>`` with ``label`` as its alt text.

    An image rather than inline SVG: WeasyPrint would otherwise run the HTML cascade over every path."""
    svg = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{fr.width_mm:.1f}mm" height="{fr.height_mm:.1f}mm" '
           f'viewBox="0 0 {fr.width:.0f} {fr.height:.0f}">' + "".join(body) + "</svg>")
    uri = "data:image/svg+xml;base64," + base64.b64encode(svg.encode("utf-8")).decode("ascii")
    return Markup(f'<img class="diagram" alt="{escape(label)}" style="width: {fr.width_mm:.1f}mm; '
                  f'height: {fr.height_mm:.1f}mm" src="{uri}">')
