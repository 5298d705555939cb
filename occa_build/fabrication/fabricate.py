"""Strips -> layers -> rivets -> tags -> unrolled, drilled, engraved parts, with closures and splices.

``fabricate`` is the whole stage as one pure function of the relaxed mesh and the parameters;
it returns plain data (parts, rivet arrays, summaries, counts) and raises a UserError subclass
with a one-line message for anything the user can fix.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from occa_build.errors import UserError
from occa_build.fabrication.closures import PartError, Segment, lap_cells, plan_segments
from occa_build.fabrication.engrave import layout
from occa_build.fabrication.layers import face_diagonals, layer_offset, normals, ray_quad
from occa_build.fabrication.parts import Part
from occa_build.fabrication.rivets import (
    CROSSING,
    ClearanceError,
    Rivets,
    crossing_rivets,
    edge_margins,
    hole_spacing,
    lap_rivets,
)
from occa_build.fabrication.strips import FAMILY_NAMES, StripSet, extract_strips
from occa_build.fabrication.tags import part_tag, strip_tags, tag_number
from occa_build.fabrication.unroll import (
    Unfolded,
    centreline,
    distortion,
    fits,
    head_rectangles,
    min_rectangle,
    outline,
    polygon_problem,
    unfold,
)


SIZE_SLACK = 5.0  # mm: how far a splice-planning estimate may be off (tab on the body's layer, end inset)


@dataclass(frozen=True)
class FabParams:
    """Everything the stage reads; the comment after each field is its project-file key."""

    inner: str = "rings"  # strips.inner
    gap: float = 2.0  # strips.gap
    allow_discontinuous: bool = False  # strips.allow_discontinuous
    thickness: float = 3.0  # material.thickness
    rivet_diameter: float = 4.1  # rivets.diameter
    edge_clearance: float = 3.0  # rivets.edge_clearance
    inner_prefix: str = "B"  # tags.inner_prefix
    outer_prefix: str = "W"  # tags.outer_prefix
    text_height: float = 6.0  # tags.text_height
    engrave: bool = True  # tags.engrave
    bay: tuple[float, float] = (980.0, 1580.0)  # cutter.bay (splice planning only)
    tab_quads: int = 1  # proposed: strips.tab_quads
    splice_cost: float | None = None  # strips.splice_cost (a fraction of the bay's area; None: fewest pieces)
    lap_rivets: int = 2  # proposed: rivets.lap_rivets (per lapped quad, even)
    label_height: float = 0.0  # proposed: tags.label_height (0 = text_height / 2, at least 2.5)
    engrave_margin: float = 1.0  # proposed: tags.margin


@dataclass(frozen=True)
class Fabrication:
    """The stage's output: parts as data, rivets as arrays, per-part and per-strip reports."""

    strips: StripSet
    tags: tuple[str, ...]
    segments: tuple[Segment, ...]
    rivets: Rivets
    parts: tuple[Part, ...]
    unfolds: tuple[Unfolded, ...]
    hole_labels: tuple[tuple[str, ...], ...]
    distortion: tuple[dict, ...]
    strip_summaries: tuple[dict, ...]
    counts: dict[str, int]
    report: dict = field(default_factory=dict)


def _check_params(p: FabParams) -> None:
    if min(p.bay) <= 0:
        raise UserError(f"cutter.bay {p.bay[0]:g} x {p.bay[1]:g} mm leaves no room for a part")
    if p.thickness <= 0 or p.rivet_diameter <= 0 or p.gap < 0 or p.edge_clearance < 0:
        raise UserError("material.thickness and rivets.diameter must be > 0, strips.gap and rivets.edge_clearance >= 0")


def _cells(strips: StripSet, seg: Segment, p: FabParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    s = strips.strips[seg.strip]
    pos, tab = seg.positions(s.n_quads)
    off = np.where(tab, layer_offset(s.colour, p.thickness, True), layer_offset(s.colour, p.thickness))
    return s.faces[pos], s.exits[pos], off, tab


def _plan(v: np.ndarray, f: np.ndarray, vn: np.ndarray, diag: np.ndarray, strips: StripSet,
          tags: tuple[str, ...], p: FabParams) -> list[Segment]:
    segs: list[Segment] = []
    price = None if p.splice_cost is None else p.splice_cost * p.bay[0] * p.bay[1]
    for i, s in enumerate(strips.strips):
        body = layer_offset(s.colour, p.thickness)
        tab = layer_offset(s.colour, p.thickness, True)

        def measure(pos: np.ndarray, is_tab: np.ndarray, s=s, body=body, tab=tab) -> tuple[str | None, float]:
            unf = unfold(v, vn, f, diag, s.faces[pos], s.exits[pos], np.where(is_tab, tab, body), is_tab)
            ring = outline(unf, p.gap)
            problem = polygon_problem(ring)
            if problem:
                return (f"overlaps itself when unrolled ({problem}; its quads turn through more than 360 degrees "
                        "around a saddle vertex)"), 0.0
            a, b = min_rectangle(ring)
            if not fits((a, b), p.bay):
                return f"needs {a:.0f} x {b:.0f} mm, more than the {p.bay[0]:g} x {p.bay[1]:g} mm bay", 0.0
            return None, a * b

        def sizes(pos: np.ndarray, s=s, body=body) -> tuple[np.ndarray, np.ndarray]:
            unf = unfold(v, vn, f, diag, s.faces[pos], s.exits[pos], np.full(len(pos), body))
            sides, simple = head_rectangles(unf, p.gap)
            near = sides - SIZE_SLACK  # candidates within the estimate's error are checked exactly
            return sides.prod(axis=1), simple & (near[:, 0] <= min(p.bay)) & (near[:, 1] <= max(p.bay))

        segs.extend(plan_segments(i, s, p.tab_quads, measure, sizes, tags[i], price))
    return segs


def _holes(unf: Unfolded, rivets: Rivets, by_face: dict[int, np.ndarray]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hole centres (H, 2), rivet ids, cells, and how far along its axis each rivet meets the layer."""
    cells = [np.full(len(by_face.get(int(fc), ())), k) for k, fc in enumerate(unf.faces)]
    cell = np.concatenate(cells + [np.zeros(0, np.int64)]).astype(np.int64)
    rid = np.concatenate([by_face.get(int(fc), np.zeros(0, np.int64)) for fc in unf.faces] + [np.zeros(0, np.int64)])
    rid = rid.astype(np.int64)
    if not len(rid):
        return np.zeros((0, 2)), rid, cell, np.zeros(0)
    tri = unf.triangles3d.reshape(-1, 2, 3, 3)[cell]
    _, k, bary, along = ray_quad(tri, rivets.centres[rid], rivets.axes[rid])
    return unf.to_2d(cell, k, bary), rid, cell, along


def _widths(v: np.ndarray, vn: np.ndarray, strips: StripSet, p: FabParams) -> list[dict]:
    out = []
    for s in strips.strips:
        x = v + layer_offset(s.colour, p.thickness) * vn
        w = np.linalg.norm(x[s.left] - x[s.right], axis=1) - p.gap
        mid = 0.5 * (x[s.left] + x[s.right])
        out.append({
            "width_min_mm": float(w.min()),
            "width_mean_mm": float(w.mean()),
            "width_max_mm": float(w.max()),
            "length_mm": float(np.linalg.norm(np.diff(mid, axis=0), axis=1).sum()),
        })
    return out


def plan_splices(vertices: np.ndarray, faces: np.ndarray, params: FabParams = FabParams()) -> tuple[Segment, ...]:
    """The pieces every strip is cut into: one closure tab per ring, splices where it does not fit the bay.

    The only part of the stage that depends on the cutter's bay (``params.bay``); ``fabricate``
    takes its result, so a bay change that splits no strip differently leaves the parts as they are.
    """
    p = params
    _check_params(p)
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    strips = extract_strips(v, f, p.inner, p.allow_discontinuous)
    tags = strip_tags(strips, p.inner_prefix, p.outer_prefix)
    return tuple(_plan(v, f, normals(v, f), face_diagonals(v, f), strips, tags, p))


def fabricate(vertices: np.ndarray, faces: np.ndarray, params: FabParams = FabParams(),
              segments: Sequence[Segment] | None = None) -> Fabrication:
    """All parts, rivets and reports for a relaxed quad mesh (mm, faces CCW seen from outside).

    ``segments`` (from :func:`plan_splices`) fixes how strips are cut; without it they are
    planned here against ``params.bay``.
    """
    p = params
    _check_params(p)
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    strips = extract_strips(v, f, p.inner, p.allow_discontinuous)
    vn = normals(v, f)
    diag = face_diagonals(v, f)
    tags = strip_tags(strips, p.inner_prefix, p.outer_prefix)
    _check_widths(v, vn, strips, tags, p)
    segments = _plan(v, f, vn, diag, strips, tags, p) if segments is None else list(segments)
    if any(g.strip >= len(strips.strips) for g in segments):
        raise ValueError("segments refer to strips this mesh does not have")

    lap_f, lap_x = [], []
    for s_idx, s in enumerate(strips.strips):
        lf, lx = lap_cells(s, [g for g in segments if g.strip == s_idx])
        lap_f.append(lf)
        lap_x.append(lx)
    rivets = crossing_rivets(v, f, diag, strips).concat(
        lap_rivets(v, f, diag, strips, np.concatenate(lap_f), np.concatenate(lap_x), p.lap_rivets)
    )
    order = np.argsort(rivets.face, kind="stable")
    bounds = np.searchsorted(rivets.face[order], np.arange(len(f) + 1))
    by_face = {i: order[bounds[i]:bounds[i + 1]] for i in range(len(f)) if bounds[i + 1] > bounds[i]}

    ids, unfolds, rings, holes, hole_rid, hole_cell = [], [], [], [], [], []
    layer_at = np.full((2, len(rivets)), np.nan)
    for g in segments:
        fc, ex, off, tab = _cells(strips, g, p)
        unf = unfold(v, vn, f, diag, fc, ex, off, tab)
        ring = outline(unf, p.gap)
        problem = polygon_problem(ring)
        tag = part_tag(tags[g.strip], g.letter)
        if problem:
            raise PartError(f"part {tag} is not a simple outline after unrolling ({problem})")
        h, rid, cell, along = _holes(unf, rivets, by_face)
        body = ~unf.tab[cell]
        layer_at[1 if strips.strips[g.strip].colour == "outer" else 0][rid[body]] = along[body]
        ids.append(tag)
        unfolds.append(unf)
        rings.append(ring)
        holes.append(h)
        hole_rid.append(rid)
        hole_cell.append(cell)

    grip = np.bincount(np.concatenate(hole_rid), minlength=len(rivets))
    rivets = rivets.with_grip(grip)
    diam = [np.full(len(h), p.rivet_diameter) for h in holes]
    _check_clearance(strips, tags, segments, ids, rings, holes, diam, hole_rid, rivets, p)
    labels = _hole_labels(segments, unfolds, ids, hole_rid, hole_cell, rivets, strips)

    parts, dist, omitted = [], [], 0
    label_h = p.label_height or max(2.5, 0.5 * p.text_height)
    for i, g in enumerate(segments):
        unf = unfolds[i]
        cl = centreline(unf)
        n_body = int((~unf.tab).sum())
        body_len = float(np.linalg.norm(np.diff(cl[: n_body + 1], axis=0), axis=1).sum())
        lap = ()
        if unf.tab.any():
            q = unf.roles2d()
            lap = ((q["L_out"][n_body - 1], q["R_out"][n_body - 1]),)
        engraving: tuple[np.ndarray, ...] = ()
        if p.engrave:
            eng = layout(rings[i], cl, holes[i], diam[i], labels[i], ids[i], p.text_height, label_h, body_len,
                         lap, p.engrave_margin)
            engraving = eng.polylines
            omitted += len(eng.omitted)
        colour = strips.strips[g.strip].colour
        parts.append(Part(ids[i], colour, rings[i], holes[i], diam[i], hole_rid[i], engraving, g.strip,
                          0 if g.count == 1 else g.index + 1))
        dist.append({"part": ids[i], **distortion(unf)})

    summaries = _summaries(v, vn, strips, tags, segments, ids, p)
    counts = _counts(strips, segments, rivets, parts, hole_cell, unfolds, omitted)
    report = _report(dist)
    spacing = layer_at[1] - layer_at[0]
    spacing = spacing[np.isfinite(spacing)]
    report["layer_spacing_at_rivets_mm"] = {
        "min": float(spacing.min(initial=np.inf)) if spacing.size else 0.0,
        "max": float(spacing.max(initial=-np.inf)) if spacing.size else 0.0,
        "nominal": p.thickness,
    }
    return Fabrication(strips, tags, tuple(segments), rivets, tuple(parts), tuple(unfolds),
                       tuple(labels), tuple(dist), tuple(summaries), counts, report)


def _check_widths(v: np.ndarray, vn: np.ndarray, strips: StripSet, tags: tuple[str, ...], p: FabParams) -> None:
    """Raise ClearanceError early for a quad too narrow to hold its rivet hole after the gap."""
    need = p.rivet_diameter + 2.0 * p.edge_clearance
    worst = None
    for i, s in enumerate(strips.strips):
        x = v + layer_offset(s.colour, p.thickness) * vn
        rung = np.linalg.norm(x[s.left] - x[s.right], axis=1)
        w = 0.5 * (rung[:-1] + rung[1:]) - p.gap
        k = int(np.argmin(w))
        if w[k] < need - 1e-9 and (worst is None or w[k] < worst[0]):
            worst = (float(w[k]), i, k)
    if worst is None:
        return
    w, i, k = worst
    face = int(strips.strips[i].faces[k])
    a, b = strips.face_strip[face]
    raise ClearanceError(
        f"rivet {face} ({tags[a]} x {tags[b]}) sits in quad {k + 1} of {tags[i]}, which is {w:.1f} mm wide after "
        f"strips.gap; a {p.rivet_diameter:g} mm hole with rivets.edge_clearance {p.edge_clearance:g} mm needs "
        f"{need:.1f} mm -- the surface pinches there: use a coarser mesh or wider branches, or a smaller rivet"
    )


def _check_clearance(strips: StripSet, tags: tuple[str, ...], segments: list[Segment], ids: list[str],
                     rings: list, holes: list, diam: list, hole_rid: list, rivets: Rivets, p: FabParams) -> None:
    """Raise ClearanceError naming the worst hole if any is closer than edge_clearance to an edge or hole."""
    worst = None
    bad = 0
    for i in range(len(segments)):
        m = edge_margins(rings[i], holes[i], diam[i])
        if len(m) and m.min() < p.edge_clearance - 1e-9:
            bad += int((m < p.edge_clearance - 1e-9).sum())
            k = int(np.argmin(m))
            if worst is None or m[k] < worst[0]:
                worst = (float(m[k]), i, int(hole_rid[i][k]), "edge")
        sp, a, b = hole_spacing(holes[i], diam[i])
        if sp < p.edge_clearance - 1e-9:
            bad += 1
            if worst is None or sp < worst[0]:
                worst = (sp, i, int(hole_rid[i][a]), f"hole of rivet {int(hole_rid[i][b])}")
    if worst is None:
        return
    found, i, r, what = worst
    pair = f"{tags[rivets.inner_strip[r]]} x {tags[rivets.outer_strip[r]]}"
    raise ClearanceError(
        f"{bad} rivet holes are too close to an edge or another hole; worst: rivet {r} ({pair}) on part {ids[i]} "
        f"leaves {found:.2f} mm to the {what}, needs rivets.edge_clearance = {p.edge_clearance:g} mm "
        f"(hole {p.rivet_diameter:g} mm, strips.gap {p.gap:g} mm) -- use wider strips (coarser mesh), a smaller "
        "rivet or gap, or lower rivets.edge_clearance"
    )


def _hole_labels(segments: list[Segment], unfolds: list[Unfolded], ids: list[str], hole_rid: list,
                 hole_cell: list, rivets: Rivets, strips: StripSet) -> list[tuple[str, ...]]:
    """The crossing part's number on every crossing-rivet hole ('' on lap holes).

    Two parts that cross more than once get ``.1``, ``.2`` ... on both, counted along the inner part.
    """
    colour = [strips.strips[g.strip].colour for g in segments]
    body_part: dict[tuple[int, str], int] = {}
    for i, (rid, cell) in enumerate(zip(hole_rid, hole_cell)):
        for r in rid[~unfolds[i].tab[cell] & (rivets.kind[rid] == CROSSING)].tolist():
            body_part[(r, colour[i])] = i
    pair_of: dict[int, tuple[int, int]] = {}
    seen: dict[tuple[int, int], list[int]] = {}
    for i, rid in enumerate(hole_rid):
        if colour[i] != "inner":
            continue
        for r in dict.fromkeys(rid[rivets.kind[rid] == CROSSING].tolist()):
            if body_part.get((r, "inner")) == i and (r, "outer") in body_part:
                key = (i, body_part[(r, "outer")])
                pair_of[r] = key
                seen.setdefault(key, []).append(r)
    suffix = {r: f".{k + 1}" for rs in seen.values() if len(rs) > 1 for k, r in enumerate(rs)}
    out = []
    for i, rid in enumerate(hole_rid):
        lab = []
        for r in rid.tolist():
            key = pair_of.get(r)
            other = None if key is None else key[1] if colour[i] == "inner" else key[0]
            lab.append("" if other is None else tag_number(ids[other]) + suffix.get(r, ""))
        out.append(tuple(lab))
    return out


def _summaries(v: np.ndarray, vn: np.ndarray, strips: StripSet, tags: tuple[str, ...], segments: list[Segment],
               ids: list[str], p: FabParams) -> list[dict]:
    widths = _widths(v, vn, strips, p)
    out = []
    for i, s in enumerate(strips.strips):
        mine = [k for k, g in enumerate(segments) if g.strip == i]
        out.append({
            "tag": tags[i],
            "colour": s.colour,
            "family": FAMILY_NAMES[s.family],
            "closed": s.closed,
            "ends": list(s.ends),
            "quads": s.n_quads,
            "segments": len(mine),
            "parts": [ids[k] for k in mine],
            **widths[i],
        })
    return out


def _counts(strips: StripSet, segments: list[Segment], rivets: Rivets, parts: list[Part], hole_cell: list,
            unfolds: list[Unfolded], omitted: int) -> dict[str, int]:
    ss = strips.strips
    n_tab_holes = sum(int(u.tab[c].sum()) for u, c in zip(unfolds, hole_cell))
    return {
        "strips.inner": sum(s.colour == "inner" for s in ss),
        "strips.outer": sum(s.colour == "outer" for s in ss),
        "strips.inner_closed": sum(s.colour == "inner" and s.closed for s in ss),
        "strips.inner_open": sum(s.colour == "inner" and not s.closed for s in ss),
        "strips.outer_closed": sum(s.colour == "outer" and s.closed for s in ss),
        "strips.outer_open": sum(s.colour == "outer" and not s.closed for s in ss),
        "rivets": len(rivets),
        "rivets.crossing": int((rivets.kind == CROSSING).sum()),
        "rivets.lap": int((rivets.kind != CROSSING).sum()),
        "rivets.three_sheet": int((rivets.grip >= 3).sum()),
        "parts": len(parts),
        "parts.inner": sum(q.colour == "inner" for q in parts),
        "parts.outer": sum(q.colour == "outer" for q in parts),
        "splices": sum(g.count - 1 for g in segments if g.index == 0),
        "closure_tabs": sum(g.closure for g in segments),
        "singular_vertices": len(strips.singular),
        "strip_breaks": len(strips.breaks),
        "holes": sum(len(q.holes) for q in parts),
        "holes.tab": n_tab_holes,
        "engraving.omitted": omitted,
    }


def _report(dist: list[dict]) -> dict:
    keys = ("nonplanarity_max_mm", "unused_diagonal_error_max", "unused_diagonal_error_max_mm",
            "rail_geodesic_curvature_max_per_m", "sagitta_mm")
    out = {}
    for k in keys:
        vals = [d[k] for d in dist]
        j = int(np.argmax(vals)) if vals else 0
        out[k] = {"max": float(vals[j]) if vals else 0.0, "part": dist[j]["part"] if vals else ""}
    return out
