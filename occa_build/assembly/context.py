"""Everything the guide template shows, as plain values and ready SVG: one dict, no I/O."""

from __future__ import annotations

import base64
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from occa_build.assembly import diagrams as dg
from occa_build.assembly.groups import Grouping
from occa_build.assembly.kit import BomRow, Kit, KitError
from occa_build.assembly.projection import Frame, View, view, view_from
from occa_build.assembly.sequence import Plan, Step
from occa_build.assembly.suspension import Suspension

if TYPE_CHECKING:
    from occa_build.assembly.guide import GuideInfo

MAIN_VIEW = view(-62.0, 28.0)
BELOW_VIEW = view(-62.0, -40.0)


def spare_rivets(total: int, spares: float) -> int:
    """Rivets to add to the order: ``spares`` of the total, rounded up."""
    return int(math.ceil(total * spares - 1e-9)) if total else 0


class _Names:
    """Tags and rivet addresses ("W-012·4 ↔ B-03·7") of one kit."""

    def __init__(self, kit: Kit) -> None:
        self.kit = kit

    def hole(self, strip: int, rivet: int) -> str:
        """``tag·hole`` of ``rivet`` on ``strip`` (the tag alone without hole numbers)."""
        k = self.kit
        inner = k.rivet_inner[rivet] == strip
        holes = k.inner_hole if inner else k.outer_hole
        return k.tags[strip] if holes is None else f"{k.tags[strip]}·{int(holes[rivet])}"

    def address(self, rivet: int, first: int | None = None) -> str:
        """Both holes of a rivet, inner strip first unless ``first`` is named."""
        a, b = int(self.kit.rivet_inner[rivet]), int(self.kit.rivet_outer[rivet])
        if first == b:
            a, b = b, a
        return f"{self.hole(a, rivet)} ↔ {self.hole(b, rivet)}"


def _mm(x: float) -> str:
    """Whole millimetres, never "-0"."""
    return str(int(round(x)) + 0)


def _group_name(g: int) -> str:
    """G1, G2, ... (groups are 0-based inside)."""
    return f"G{g + 1}"


def default_bom(kit: Kit) -> tuple[BomRow, ...]:
    """One bill-of-materials row per strip, on no sheet (a guide without nesting)."""
    return tuple(BomRow(kit.tags[i], i, kit.colours[i], float(kit.length[i]), int(kit.holes[i]))
                 for i in range(kit.n_strips))


def _bom(grouping: Grouping, rows: tuple[BomRow, ...]) -> list[dict[str, Any]]:
    if any(not 0 <= b.strip < len(grouping.strip_group) for b in rows):
        raise KitError("a bill-of-materials row names a strip index out of range")
    return [{"part": r.part, "colour": r.colour, "group": _group_name(int(grouping.strip_group[r.strip])),
             "length": f"{r.length:.0f}", "holes": int(r.holes), "sheet": r.sheet or "—"} for r in rows]


def _step(kit: Kit, sc: dg.Scene, names: _Names, st: Step, of: int, placed: np.ndarray, v: View,
          fr: Frame) -> dict[str, Any]:
    new = list(st.strips)
    rivets = np.asarray(st.rivets, np.int64)
    owner = {}
    for r in rivets.tolist():
        pair = [x for x in new if x in (int(kit.rivet_inner[r]), int(kit.rivet_outer[r]))]
        owner.setdefault(pair[0], []).append(r)
    by_strip = [{"tag": kit.tags[s], "colour": kit.colours[s], "count": len(owner.get(s, [])),
                 "addresses": [names.address(r, s) for r in owner.get(s, [])]} for s in new]
    if st.number == 1:
        by_strip = [{"tag": ", ".join(f"{kit.tags[s]} ({kit.colours[s]})" for s in new), "colour": "start",
                     "count": len(rivets), "addresses": [names.address(int(r)) for r in rivets]}]
    label = f"Group {st.group + 1} step {st.number}: " + ", ".join(kit.tags[s] for s in new)
    return {
        "id": f"step-{st.group + 1}-{st.number}", "group": st.group + 1, "number": st.number, "of": of,
        "strips": by_strip, "rivets": len(rivets), "done": st.group_done, "total": st.group_total,
        "remaining": st.group_total - st.group_done, "seed": st.number == 1,
        "svg": dg.step_view(kit, sc, placed, new, rivets, v, fr, label),
    }


def _groups(kit: Kit, sc: dg.Scene, grouping: Grouping, plan: Plan, names: _Names, com: np.ndarray,
            content: tuple[float, float]) -> list[dict[str, Any]]:
    w, h = content
    cents = kit.centroids()
    out = []
    for g in grouping.groups:
        members = np.asarray(g.strips, np.int64)
        inner = int(kit.is_inner[members].sum())
        gc = (cents[members] * kit.mass[members, None]).sum(axis=0) / kit.mass[members].sum()
        v = view_from(gc - com, 30.0, MAIN_VIEW)
        fr = dg.fit(sc, members, v, (w, 0.58 * h))
        steps = plan.group_steps(g.index)
        placed = np.zeros(kit.n_strips, bool)
        pages = []
        for st in steps:
            pages.append(_step(kit, sc, names, st, len(steps), np.flatnonzero(placed), v, fr))
            placed[list(st.strips)] = True
        others = np.flatnonzero(grouping.strip_group != g.index)
        here = dg.join_view(kit, sc, others, members, np.zeros(0, np.int64), MAIN_VIEW,
                            dg.fit(sc, np.arange(kit.n_strips), MAIN_VIEW, (0.62 * w, 0.36 * h)),
                            f"Where group {g.index + 1} sits in the installation")
        e = g.box.extents
        out.append({
            "id": f"group-{g.index + 1}", "n": g.index + 1, "name": _group_name(g.index),
            "colour": dg.GROUP_COLOURS[g.index % len(dg.GROUP_COLOURS)],
            "strips": len(members), "inner": inner, "outer": len(members) - inner, "rivets": len(g.rivets),
            "mass": f"{g.mass:.1f}", "extents": f"{e[0]:.0f} × {e[1]:.0f} × {e[2]:.0f}", "frame": g.box.frame,
            "fits": g.box.fits, "steps": pages, "here": here,
            "tags": [kit.tags[s] for s in members],
        })
    return out


def _joins(kit: Kit, sc: dg.Scene, grouping: Grouping, plan: Plan, names: _Names,
           content: tuple[float, float]) -> list[dict[str, Any]]:
    w, h = content
    fr = dg.fit(sc, np.arange(kit.n_strips), MAIN_VIEW, (w, 0.45 * h))
    joined = grouping.strip_group == plan.first_group
    out = []
    for j in plan.joins:
        new = np.flatnonzero(grouping.strip_group == j.group)
        rivets = np.asarray(j.rivets, np.int64)
        newside = [int(kit.rivet_inner[r]) if grouping.strip_group[kit.rivet_inner[r]] == j.group
                   else int(kit.rivet_outer[r]) for r in rivets]
        addr = sorted(names.address(int(r), s) for r, s in zip(rivets, newside))
        svg = dg.join_view(kit, sc, np.flatnonzero(joined), new, rivets, MAIN_VIEW, fr,
                           f"Join {j.number}: group {j.group + 1}")
        out.append({"id": f"join-{j.number}", "number": j.number, "group": j.group + 1,
                    "onto": ", ".join(_group_name(o) for o in j.onto), "count": len(rivets), "done": j.done,
                    "total": j.total, "addresses": addr, "svg": svg})
        joined |= grouping.strip_group == j.group
    return out


def _suspension(kit: Kit, sc: dg.Scene, sus: Suspension | None, names: _Names,
                content: tuple[float, float]) -> dict[str, Any] | None:
    if sus is None:
        return None
    w, h = content
    pts = np.array([p.position for p in sus.points])
    texts = [f"H{i + 1}: {p.load_kg:.1f} kg" for i, p in enumerate(sus.points)]
    rows = [{"name": f"H{i + 1}", "at": names.address(p.rivet), "x": _mm(p.position[0]),
             "y": _mm(p.position[1]), "z": _mm(p.position[2]), "n": f"{p.load_n:.0f}",
             "kg": f"{p.load_kg:.1f}"} for i, p in enumerate(sus.points)]
    return {"svg": dg.plan_view(kit, sc, pts, texts, np.array(sus.centre_of_mass), (w, 0.5 * h),
                                "Plan view with hanging points"),
            "points": rows, "mass": f"{sus.mass_kg:.1f}", "weight": f"{sus.weight_n:.0f}",
            "sum_n": f"{sum(p.load_n for p in sus.points):.0f}",
            "sum_kg": f"{sum(p.load_kg for p in sus.points):.1f}",
            "com": ", ".join(_mm(c) for c in sus.centre_of_mass), "margin": f"{sus.margin_mm:.0f}",
            "max_kg": f"{max(p.load_kg for p in sus.points):.1f}"}


def _showcase_rivet(kit: Kit, sc: dg.Scene) -> int:
    """A crossing where both strips go on through (a piece either side), the highest such."""
    c = kit.rivet_centres

    def through(strip: int, r: int) -> bool:
        idx = dg.around(sc, strip, c[r])
        if len(idx) < 3:
            return False
        d = sc.centre[idx] - c[r]
        return bool(d[1] @ d[2] < 0)

    ok = np.array([through(int(kit.rivet_inner[r]), r) and through(int(kit.rivet_outer[r]), r)
                   for r in range(len(c))])
    return int(np.lexsort((np.arange(len(c)), -np.round(c[:, 2], 3), ~ok))[0])


def guide_context(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None, info: GuideInfo,
                  content: tuple[float, float]) -> dict[str, Any]:
    """Template variables for the main part of ``guide.html.j2`` (everything but the appendices)."""
    w, h = content
    sc = dg.scene(kit)
    names = _Names(kit)
    com = (kit.centroids() * kit.mass[:, None]).sum(axis=0) / kit.mass.sum()
    pts = np.concatenate([r.reshape(-1, 3) for r in kit.ribbons])
    size = np.ptp(pts, axis=0)
    inner = int(kit.is_inner.sum())
    total = kit.n_rivets + info.prep_rivets
    spares = spare_rivets(total, info.spares)
    groups = _groups(kit, sc, grouping, plan, names, com, content)
    crossing = None
    if total:
        r0 = _showcase_rivet(kit, sc)
        a, b = int(kit.rivet_inner[r0]), int(kit.rivet_outer[r0])
        crossing = {"svg": dg.crossing_view(kit, sc, r0, (0.55 * w, 0.3 * h),
                                            [kit.tags[a], kit.tags[b]], "Close-up of one crossing"),
                    "inner": kit.tags[a], "outer": kit.tags[b], "address": names.address(r0)}
    return {
        "info": info,
        "title": info.title or info.name,
        "stats": {"strips": kit.n_strips, "inner": inner, "outer": kit.n_strips - inner, "rivets": total,
                  "groups": len(grouping.groups), "steps": len(plan.steps), "joins": len(plan.joins),
                  "size": " × ".join(f"{s:.0f}" for s in size), "mass": f"{kit.mass.sum():.1f}"},
        "tools": {"grip": f"{2 * info.thickness:g}", "diameter": f"{info.rivet_diameter:g}", "total": total,
                  "prep_rivets": info.prep_rivets,
                  "group_rivets": kit.n_rivets - len(grouping.cut_rivets), "join_rivets": len(grouping.cut_rivets),
                  "spares": spares, "spare_pct": f"{100 * info.spares:g}", "order": total + spares},
        "cover": dg.model_view(kit, sc, MAIN_VIEW, (w, 0.5 * h), "The finished installation"),
        "map": [dg.group_map(kit, sc, grouping.strip_group, MAIN_VIEW, (w, 0.34 * h), "Groups seen from above"),
                dg.group_map(kit, sc, grouping.strip_group, BELOW_VIEW, (w, 0.3 * h), "Groups seen from below")],
        "box": " × ".join(f"{b:.0f}" for b in grouping.box),
        "crossing": crossing,
        "groups": groups,
        "joins": _joins(kit, sc, grouping, plan, names, content),
        "first_group": plan.first_group + 1,
        "suspension": _suspension(kit, sc, suspension, names, content),
    }


def appendix_context(grouping: Grouping, info: GuideInfo, bom: tuple[BomRow, ...],
                     sheets: tuple[bytes, ...] = ()) -> dict[str, Any]:
    """Template variables for the appendices: the bill of materials and the sheet thumbnails (SVG)."""
    return {
        "info": info,
        "title": info.title or info.name,
        "bom": _bom(grouping, bom),
        "sheets": [{"n": i + 1, "uri": "data:image/svg+xml;base64," + base64.b64encode(s).decode("ascii")}
                   for i, s in enumerate(sheets)],
    }
