"""Assembly results as JSON-able dicts (for the task cache and report.json) and back."""

from __future__ import annotations

from typing import Any

import numpy as np

from occa_build.assembly.boxes import BoxFit
from occa_build.assembly.groups import Group, Grouping
from occa_build.assembly.kit import Kit
from occa_build.assembly.sequence import Join, Plan, Step
from occa_build.assembly.suspension import HangPoint, Suspension


def grouping_data(g: Grouping) -> dict[str, Any]:
    """Everything in a Grouping as lists, ints, floats and strings."""
    return {
        "groups": [{"index": x.index, "strips": list(x.strips), "rivets": list(x.rivets), "mass": x.mass,
                    "box": {"extents": list(x.box.extents), "frame": x.box.frame, "excess": x.box.excess}}
                   for x in g.groups],
        "strip_group": g.strip_group.tolist(), "cut_rivets": list(g.cut_rivets), "box": list(g.box),
        "tolerance": g.tolerance,
    }


def grouping_from(d: dict[str, Any]) -> Grouping:
    """Inverse of :func:`grouping_data`."""
    groups = tuple(Group(int(x["index"]), tuple(x["strips"]), tuple(x["rivets"]), float(x["mass"]),
                         BoxFit(tuple(x["box"]["extents"]), x["box"]["frame"], float(x["box"]["excess"])))
                   for x in d["groups"])
    return Grouping(groups, np.asarray(d["strip_group"], np.int64), tuple(d["cut_rivets"]), tuple(d["box"]),
                    float(d["tolerance"]))


def plan_data(p: Plan) -> dict[str, Any]:
    """Steps and joins as plain lists."""
    return {
        "steps": [{"group": s.group, "number": s.number, "strips": list(s.strips), "rivets": list(s.rivets),
                   "group_done": s.group_done, "group_total": s.group_total} for s in p.steps],
        "joins": [{"number": j.number, "group": j.group, "onto": list(j.onto), "rivets": list(j.rivets),
                   "done": j.done, "total": j.total} for j in p.joins],
        "first_group": p.first_group,
    }


def plan_from(d: dict[str, Any]) -> Plan:
    """Inverse of :func:`plan_data`."""
    steps = tuple(Step(s["group"], s["number"], tuple(s["strips"]), tuple(s["rivets"]), s["group_done"],
                       s["group_total"]) for s in d["steps"])
    joins = tuple(Join(j["number"], j["group"], tuple(j["onto"]), tuple(j["rivets"]), j["done"], j["total"])
                  for j in d["joins"])
    return Plan(steps, joins, int(d["first_group"]))


def suspension_data(s: Suspension) -> dict[str, Any]:
    """Hanging points and loads as plain values."""
    return {"points": [{"rivet": p.rivet, "position": list(p.position), "load_n": p.load_n, "load_kg": p.load_kg}
                       for p in s.points],
            "centre_of_mass": list(s.centre_of_mass), "mass_kg": s.mass_kg, "weight_n": s.weight_n,
            "margin_mm": s.margin_mm, "residual_n": s.residual_n}


def suspension_from(d: dict[str, Any]) -> Suspension:
    """Inverse of :func:`suspension_data`."""
    pts = tuple(HangPoint(int(p["rivet"]), tuple(p["position"]), float(p["load_n"]), float(p["load_kg"]))
                for p in d["points"])
    return Suspension(pts, tuple(d["centre_of_mass"]), float(d["mass_kg"]), float(d["weight_n"]),
                      float(d["margin_mm"]), float(d["residual_n"]))


def summary(kit: Kit, g: Grouping, p: Plan, s: Suspension | None) -> dict[str, Any]:
    """The assembly section of report.json: groups, joins, steps and hanging loads, rounded."""
    out: dict[str, Any] = {
        "groups": [{"group": x.index + 1, "strips": len(x.strips), "rivets": len(x.rivets),
                    "mass_kg": round(x.mass, 3), "box_mm": [round(e, 1) for e in x.box.extents],
                    "box_frame": x.box.frame, "steps": len(p.group_steps(x.index))} for x in g.groups],
        "join_rivets": len(g.cut_rivets),
        "mass_spread": round(g.spread, 4) if len(g.groups) > 1 else 0.0,
        "steps": len(p.steps),
        "joins": [{"group": j.group + 1, "onto": [o + 1 for o in j.onto], "rivets": len(j.rivets)} for j in p.joins],
        "rivets": kit.n_rivets,
    }
    if s is not None:
        out["hanging_points"] = [{"rivet": h.rivet, "position_mm": [round(c, 1) for c in h.position],
                                  "load_n": round(h.load_n, 2), "load_kg": round(h.load_kg, 3)} for h in s.points]
    return out
