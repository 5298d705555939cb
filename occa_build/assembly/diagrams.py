"""The guide's drawings, all projected from the kit's ribbons: model, groups, steps, joins, plan.

Each strip class (hidden, placed, new, a group colour, ...) has four styles: inner or outer
strip, seen from its outer or inner face. Pieces of one quad sort by depth with the outer
strip in front when seen from outside, the inner one when seen from inside.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from markupsafe import Markup
from scipy.spatial import cKDTree

from occa_build.assembly.kit import Kit
from occa_build.assembly.projection import (TOP, Frame, Style, View, dots_svg, frame, labels_svg, outline_svg,
                                            polygons_svg, svg_document)

GROUP_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
                 "#7f7f7f", "#bcbd22")
HIGHLIGHT = ("#b3261e", "#f4a300")
RIVET = "#0b63ce"


@dataclass(frozen=True)
class Scene:
    """Every ribbon quad of the kit with its strip, colour, centre and outward normal."""

    polys: np.ndarray
    strip: np.ndarray
    outer: np.ndarray
    centre: np.ndarray
    normal: np.ndarray


def scene(kit: Kit) -> Scene:
    """Flatten the kit's ribbons into one array of pieces."""
    polys = np.concatenate(kit.ribbons)
    strip = np.repeat(np.arange(kit.n_strips), [len(r) for r in kit.ribbons])
    n = np.cross(polys[:, 2] - polys[:, 0], polys[:, 3] - polys[:, 1])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return Scene(polys, strip, ~kit.is_inner[strip], polys.mean(axis=1), n)


def _shade(hex_colour: str, k: float) -> str:
    """Mix a colour toward black (k < 0) or white (k > 0)."""
    c = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], np.float64)
    c = c + (255.0 - c) * k if k > 0 else c * (1.0 + k)
    return "#" + "".join(f"{int(round(v)):02x}" for v in np.clip(c, 0, 255))


def quartet(inner: str, outer: str, stroke: str, width: float = 1.2) -> list[Style]:
    """Styles for (inner front, inner back, outer front, outer back) of one strip class."""
    return [Style(inner, stroke, width), Style(_shade(inner, 0.25), stroke, width),
            Style(outer, stroke, width), Style(_shade(outer, -0.18), stroke, width)]


MODEL = quartet("#262626", "#fafafa", "#6b6b6b")
PLACED = quartet("#8f8f8f", "#e3e3e3", "#a8a8a8")
NEW = quartet(HIGHLIGHT[0], HIGHLIGHT[1], "#5a1a00", 1.6)
GHOST = quartet("#d5d5d5", "#f3f3f3", "#dddddd", 0.8)


def group_styles(n: int) -> list[Style]:
    """One quartet per group: dark shade for inner strips, light for outer."""
    out: list[Style] = []
    for g in range(n):
        c = GROUP_COLOURS[g % len(GROUP_COLOURS)]
        out += quartet(_shade(c, -0.35), _shade(c, 0.45), _shade(c, -0.6), 1.0)
    return out


def _pieces(sc: Scene, strip_class: np.ndarray, v: View) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Visible pieces, their depth keys and style indices for per-strip classes (-1 hidden)."""
    cls = strip_class[sc.strip]
    keep = cls >= 0
    front = (sc.normal[keep] @ v.toward) >= 0
    outer = sc.outer[keep]
    bias = np.where(outer == front, 0.01, -0.01)
    depth = sc.centre[keep] @ v.toward + bias
    style = cls[keep] * 4 + outer * 2 + ~front
    return sc.polys[keep], depth, style.astype(np.int64)


def fit(sc: Scene, strips: np.ndarray, v: View, max_mm: tuple[float, float]) -> Frame:
    """Frame around the given strips' pieces."""
    pick = np.isin(sc.strip, strips)
    xy, _ = v.project(sc.polys[pick].reshape(-1, 3))
    return frame(xy, max_mm)


def model(sc: Scene, strip_class: np.ndarray, styles: Sequence[Style], v: View, fr: Frame) -> list[str]:
    """Path elements of the strips with a class (>= 0), painter-sorted."""
    polys, depth, style = _pieces(sc, strip_class, v)
    return polygons_svg(polys, depth, style, styles, v, fr)


def model_view(kit: Kit, sc: Scene, v: View, max_mm: tuple[float, float], label: str) -> Markup:
    """The whole installation, inner strips dark, outer light."""
    fr = fit(sc, np.arange(kit.n_strips), v, max_mm)
    return svg_document(fr, model(sc, np.zeros(kit.n_strips, np.int64), MODEL, v, fr), label)


def group_map(kit: Kit, sc: Scene, strip_group: np.ndarray, v: View, max_mm: tuple[float, float],
              label: str) -> Markup:
    """Each group in its colour, labelled G1, G2, ... at its centre."""
    n = int(strip_group.max()) + 1
    fr = fit(sc, np.arange(kit.n_strips), v, max_mm)
    body = model(sc, strip_group.astype(np.int64), group_styles(n), v, fr)
    body.append(labels_svg(group_label_points(sc, strip_group, v), [f"G{g + 1}" for g in range(n)], 70, v, fr))
    return svg_document(fr, body, label)


def step_view(kit: Kit, sc: Scene, placed: np.ndarray, new: Sequence[int],
              rivets: np.ndarray, v: View, fr: Frame, label: str) -> Markup:
    """A group so far: placed strips grey, new ones highlighted (dashed where hidden), rivets as dots."""
    cls = np.full(kit.n_strips, -1, np.int64)
    cls[placed] = 0
    cls[list(new)] = 1
    body = model(sc, cls, PLACED + NEW, v, fr)
    hidden = np.isin(sc.strip, list(new))
    body.append(outline_svg(sc.polys[hidden], Style("none", HIGHLIGHT[0], 2.2, "9 7"), v, fr))
    body.append(dots_svg(kit.rivet_centres[rivets], 11, RIVET, "#ffffff", v, fr))
    body.append(labels_svg(label_points(sc, list(new), v), [kit.tags[s] for s in new], 44, v, fr))
    return svg_document(fr, body, label)


def visible(sc: Scene, v: View, keep: np.ndarray) -> np.ndarray:
    """Pieces (among ``keep``) whose screen centre no nearer kept piece covers, roughly."""
    idx = np.flatnonzero(keep)
    xy, depth = v.project(sc.centre[idx])
    pxy, _ = v.project(sc.polys[idx])
    radius = 0.5 * float(np.median(np.linalg.norm(pxy[:, 2] - pxy[:, 0], axis=1)))
    pairs = cKDTree(xy).query_pairs(max(radius, 1e-9), output_type="ndarray")
    hidden = np.zeros(len(idx), bool)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        hidden[np.where(depth[i] < depth[j], i, j)] = True
    out = np.zeros(len(sc.strip), bool)
    out[idx[~hidden]] = True
    return out


def group_label_points(sc: Scene, strip_group: np.ndarray, v: View) -> np.ndarray:
    """A visible piece of each group near the middle of its visible part, to write its name on."""
    group = strip_group[sc.strip]
    seen = visible(sc, v, np.ones(len(sc.strip), bool))
    xy, depth = v.project(sc.centre)
    out = []
    for g in range(int(strip_group.max()) + 1):
        idx = np.flatnonzero((group == g) & seen)
        if not len(idx):
            idx = np.flatnonzero(group == g)
        off = np.linalg.norm(xy[idx] - np.median(xy[idx], axis=0), axis=1)
        out.append(sc.centre[idx[np.lexsort((idx, off))[0]]])
    return np.array(out)


def label_points(sc: Scene, strips: Sequence[int], v: View) -> np.ndarray:
    """Where to write each strip's tag: its piece nearest the viewer, so the label sits on the strip."""
    depth = sc.centre @ v.toward
    out = []
    for s in strips:
        idx = np.flatnonzero(sc.strip == s)
        out.append(sc.centre[idx[np.argmax(depth[idx])]])
    return np.array(out).reshape(-1, 3)


def join_view(kit: Kit, sc: Scene, joined: np.ndarray, new: np.ndarray, rivets: np.ndarray, v: View,
              fr: Frame, label: str) -> Markup:
    """Groups already joined grey, the group being joined highlighted, its field rivets as dots."""
    cls = np.full(kit.n_strips, -1, np.int64)
    cls[joined] = 0
    cls[new] = 1
    body = model(sc, cls, PLACED + NEW, v, fr)
    body.append(dots_svg(kit.rivet_centres[rivets], 10, RIVET, "#ffffff", v, fr))
    return svg_document(fr, body, label)


def plan_view(kit: Kit, sc: Scene, points: np.ndarray, texts: Sequence[str], com: np.ndarray,
              max_mm: tuple[float, float], label: str) -> Markup:
    """Seen from above: the model light grey, hanging points and the centre of mass marked."""
    fr = fit(sc, np.arange(kit.n_strips), TOP, max_mm)
    body = model(sc, np.zeros(kit.n_strips, np.int64), GHOST, TOP, fr)
    xy = fr.to_svg(TOP.project(np.asarray(com, np.float64).reshape(1, 3))[0])[0]
    x, y = (int(round(c)) for c in xy)
    body.append(f'<path d="M{x - 30} {y}L{x + 30} {y}M{x} {y - 30}L{x} {y + 30}" stroke="#000" stroke-width="5"/>')
    body.append(dots_svg(points, 22, HIGHLIGHT[0], "#ffffff", TOP, fr))
    lift = np.asarray(points, np.float64) + np.array([0.0, 1.0, 0.0]) * 60.0 / fr.scale
    body.append(labels_svg(lift, texts, 48, TOP, fr))
    return svg_document(fr, body, label)


def around(sc: Scene, strip: int, point: np.ndarray, k: int = 3) -> np.ndarray:
    """Indices of the ``k`` pieces of ``strip`` nearest ``point``."""
    idx = np.flatnonzero(sc.strip == strip)
    d = np.linalg.norm(sc.centre[idx] - point, axis=1)
    return idx[np.lexsort((idx, d))[:k]]


def crossing_view(kit: Kit, sc: Scene, rivet: int, max_mm: tuple[float, float], texts: Sequence[str],
                  label: str) -> Markup:
    """Close-up of one inner and one outer strip around a rivet, seen along its axis from outside."""
    a, b = int(kit.rivet_inner[rivet]), int(kit.rivet_outer[rivet])
    c = kit.rivet_centres[rivet]
    near = np.zeros(len(sc.strip), bool)
    near[np.concatenate([around(sc, a, c), around(sc, b, c)])] = True
    n = sc.normal[around(sc, b, c, 1)[0]]
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(helper, n)
    right /= np.linalg.norm(right)
    v = View(right, np.cross(n, right), n)
    sub = Scene(sc.polys[near], sc.strip[near], sc.outer[near], sc.centre[near], sc.normal[near])
    xy, _ = v.project(sub.polys.reshape(-1, 3))
    fr = frame(xy, max_mm, pad=0.12)
    cls = np.full(kit.n_strips, -1, np.int64)
    cls[[a, b]] = 0
    body = model(sub, cls, MODEL, v, fr)
    body.append(dots_svg(c[None], 16, RIVET, "#ffffff", v, fr))
    ends = []
    for s in (a, b):
        pts = sub.centre[sub.strip == s]
        ends.append(pts[np.argmax(np.linalg.norm(pts - c, axis=1))])
    body.append(labels_svg(np.array(ends), texts, 60, v, fr, fill="#0b63ce"))
    return svg_document(fr, body, label)
