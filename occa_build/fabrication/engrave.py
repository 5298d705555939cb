"""Lay out a part's engraving: its tag with an arrow toward end ``b``, hole labels, lap lines.

Everything is single-stroke text in the part frame, which is seen from the visible face, so
it reads correctly on the installed part. The tag runs along the centre line from end ``a``
to end ``b`` followed by an arrow pointing to ``b``. A crossing hole is labelled
``<number of the crossing part>.<hole number on it>`` (holes numbered from end ``a``), so a
crew holding either part finds the matching pair; labels sit next to their hole along the
strip, across it, or beside it, whichever has room. Every item keeps ``margin`` from the
part edge, from every hole and from the other items; items without room are listed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops

from occa_build.fabrication.font import text_polylines, text_width


@dataclass(frozen=True)
class Engraving:
    """Polylines to engrave and what could not be placed."""

    polylines: tuple[np.ndarray, ...]
    omitted: tuple[str, ...]


class _Layout:
    """Free-space bookkeeping on one part."""

    def __init__(self, outline: np.ndarray, holes: np.ndarray, diameters: np.ndarray, centre: np.ndarray,
                 margin: float) -> None:
        self.margin = margin
        self.region = shapely.Polygon(outline).buffer(-margin)
        shapely.prepare(self.region)
        self.shapes = [shapely.Point(p).buffer(0.5 * d + margin, quad_segs=4) for p, d in zip(holes, diameters)]
        self.boxes = [s.bounds for s in self.shapes]
        self.centre = centre
        self.s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])
        self.length = float(self.s[-1])

    def project(self, p: np.ndarray) -> float:
        """Arc length of the centre-line point closest to ``p``."""
        a, b = self.centre[:-1], self.centre[1:]
        ab = b - a
        t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
        k = int(np.argmin(d))
        return float(self.s[k] + t[k] * (self.s[k + 1] - self.s[k]))

    def frame(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Point and unit tangent of the centre line at arc length ``s``."""
        s = min(max(s, 0.0), self.length)
        k = int(np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2))
        seg = self.centre[k + 1] - self.centre[k]
        ln = self.s[k + 1] - self.s[k]
        p = self.centre[k] + seg * ((s - self.s[k]) / ln if ln > 0 else 0.0)
        return p, seg / max(np.linalg.norm(seg), 1e-300)

    def _free(self, shape: shapely.Geometry) -> bool:
        if not self.region.contains(shape):
            return False
        x0, y0, x1, y1 = shape.bounds
        return not any(
            b[0] <= x1 and x0 <= b[2] and b[1] <= y1 and y0 <= b[3] and shape.intersects(o)
            for b, o in zip(self.boxes, self.shapes)
        )

    def _take(self, shape: shapely.Geometry) -> None:
        grown = shape.buffer(self.margin, quad_segs=2)
        self.shapes.append(grown)
        self.boxes.append(grown.bounds)

    def text(self, text: str, height: float, anchor: np.ndarray, direction: np.ndarray) -> list[np.ndarray] | None:
        """Strokes of ``text`` whose baseline starts at ``anchor`` along ``direction``, if free."""
        w = text_width(text, height)
        up = np.array([-direction[1], direction[0]])
        run, rise = w * direction, height * up
        box = shapely.Polygon([anchor, anchor + run, anchor + run + rise, anchor + rise])
        if not self._free(box):
            return None
        self._take(box)
        return text_polylines(text, height, tuple(anchor), tuple(direction))

    def along(self, text: str, height: float, s0: float, lateral: float) -> list[np.ndarray] | None:
        """``text`` along the centre line from arc length ``s0``, centred ``lateral`` to its left."""
        w = text_width(text, height)
        p, t = self.frame(s0 + 0.5 * w)
        up = np.array([-t[1], t[0]])
        return self.text(text, height, p - 0.5 * w * t + (lateral - 0.5 * height) * up, t)

    def line(self, a: np.ndarray, b: np.ndarray) -> list[np.ndarray] | None:
        """The part of segment a-b inside the free region, or None."""
        seg = self.region.intersection(shapely.LineString([a, b]))
        if seg.is_empty or seg.geom_type != "LineString" or any(seg.intersects(o) for o in self.shapes):
            return None
        trim = 0.05 * self.margin
        if seg.length <= 4 * trim:
            return None
        seg = shapely.ops.substring(seg, trim, seg.length - trim)
        self._take(seg)
        return [np.asarray(seg.coords)]


def _hole_label(lay: _Layout, text: str, h: float, p: np.ndarray, r: float) -> list[np.ndarray] | None:
    """Try after, before, across (up, down) and beside the hole at ``p`` of radius ``r``."""
    s = lay.project(p)
    _, t = lay.frame(s)
    up = np.array([-t[1], t[0]])
    w = text_width(text, h)
    g = r + 1.5 * lay.margin
    side = r + lay.margin + 0.5 * h
    tries = (
        lambda: lay.text(text, h, p + g * t - 0.5 * h * up, t),
        lambda: lay.text(text, h, p - (g + w) * t - 0.5 * h * up, t),
        lambda: lay.text(text, h, p + g * up + 0.5 * h * t, up),
        lambda: lay.text(text, h, p - g * up - 0.5 * h * t, -up),
        lambda: lay.text(text, h, p - 0.5 * w * t + (side - 0.5 * h) * up, t),
        lambda: lay.text(text, h, p - 0.5 * w * t - (side + 0.5 * h) * up, t),
    )
    for attempt in tries:
        got = attempt()
        if got:
            return got
    return None


def layout(outline: np.ndarray, centre: np.ndarray, holes: np.ndarray, diameters: np.ndarray,
           labels: tuple[str, ...], tag: str, tag_height: float, label_height: float,
           body_length: float, lap_lines: tuple[tuple[np.ndarray, np.ndarray], ...] = (),
           margin: float = 1.0) -> Engraving:
    """Engraving of one part; ``body_length`` is the centre-line length before any tab."""
    lay = _Layout(outline, holes, diameters, centre, margin)
    out: list[np.ndarray] = []
    omitted: list[str] = []
    r = 0.5 * np.asarray(diameters, np.float64)
    s_holes = np.array([lay.project(p) for p in holes]) if len(holes) else np.zeros(0)
    for a, b in lap_lines:
        _keep(lay.line(a, b), "lap line", out, omitted)

    text = tag + " >"
    r_max = float(r.max(initial=0.0))
    starts = np.unique(np.round(np.concatenate([[margin], s_holes + r + 1.5 * margin]), 6))
    got = None
    for h in (tag_height, 0.75 * tag_height, 0.5 * tag_height, label_height):
        w = text_width(text, h)
        lats = [0.0] + [sg * (r_max + margin + 0.5 * h + j * (0.5 * h)) for j in range(4) for sg in (1.0, -1.0)]
        for s0 in starts[starts + w <= body_length - margin]:
            for lat in lats:
                near = (abs(lat) - 0.5 * h < r + margin) & (s_holes + r + margin > s0) & (s_holes - r - margin < s0 + w)
                if near.any():
                    continue
                got = lay.along(text, h, float(s0), lat)
                if got:
                    break
            if got:
                break
        if got:
            break
    _keep(got, f"tag {tag}", out, omitted)

    for i in np.argsort(s_holes, kind="stable"):
        if labels[i]:
            _keep(_hole_label(lay, labels[i], label_height, holes[i], r[i]), f"hole label {labels[i]}", out, omitted)
    return Engraving(tuple(out), tuple(omitted))


def _keep(got: list[np.ndarray] | None, what: str, out: list[np.ndarray], omitted: list[str]) -> None:
    if got:
        out.extend(got)
    else:
        omitted.append(what)
