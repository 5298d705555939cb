"""Machine estimates from the sheet drawings: cut lengths, times, material use and the bill of materials."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from occa_build.fabrication.cutfiles import CUT_INNER, CUT_OUTER, DRILL, ENGRAVE, SheetDrawing
from occa_build.fabrication.materials import Cutter, Material
from occa_build.fabrication.nesting import NestResult
from occa_build.fabrication.parts import Part


@dataclass(frozen=True)
class SheetTime:
    """Cut lengths (mm) per operation, pierces, drill points and estimated seconds for one sheet."""

    index: int
    colour: str
    lengths: dict[str, float]
    pierces: int
    drills: int
    travel: float
    seconds: float


def _length(points: np.ndarray, closed: bool) -> float:
    """Polyline length, closing segment included when closed."""
    p = np.vstack([points, points[:1]]) if closed else points
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def sheet_time(drawing: SheetDrawing, cutter: Cutter, travel_speed: float = 200.0,
               drill_time: float = 1.0) -> SheetTime:
    """Estimated machine time: cut/engrave length over speed, a pierce per contour, drills, head travel."""
    lengths = {CUT_OUTER.name: 0.0, CUT_INNER.name: 0.0, ENGRAVE.name: 0.0}
    pierces = drills = 0
    starts = []
    for e in drawing.entities:
        if e.layer not in lengths and e.layer != DRILL.name:
            continue
        starts.append(e.points[0])
        if e.kind == "point":
            drills += 1
            continue
        pierces += 1
        lengths[e.layer] += 2 * np.pi * e.radius if e.kind == "circle" else _length(e.points, e.closed)
    travel = _length(np.array(starts), False) if starts else 0.0
    seconds = ((lengths[CUT_OUTER.name] + lengths[CUT_INNER.name]) / cutter.cut_speed
               + lengths[ENGRAVE.name] / cutter.engrave_speed + pierces * cutter.pierce_time
               + drills * drill_time + travel / travel_speed)
    return SheetTime(drawing.index, drawing.colour, {k: round(v, 3) for k, v in lengths.items()}, pierces, drills,
                     round(travel, 3), round(seconds, 3))


@dataclass(frozen=True)
class MaterialUse:
    """Sheets, sheet area (m^2), part area (m^2) and masses (kg) for one colour."""

    colour: str
    sheets: int
    sheet_area_m2: float
    part_area_m2: float
    sheet_mass_kg: float
    part_mass_kg: float


def material_use(result: NestResult, material: Material, thickness: float) -> list[MaterialUse]:
    """Area and mass (thickness x area x density) of sheets and parts, per colour."""
    rows = []
    for colour in dict.fromkeys(s.colour for s in result.sheets):
        sheets = [s for s in result.sheets if s.colour == colour]
        sheet_area = sum(s.width * s.height for s in sheets)
        part_area = sum(s.part_area for s in sheets)
        rows.append(MaterialUse(colour, len(sheets), round(sheet_area * 1e-6, 6), round(part_area * 1e-6, 6),
                                round(material.mass_kg(sheet_area, thickness), 4),
                                round(material.mass_kg(part_area, thickness), 4)))
    return rows


def centreline_length(part: Part) -> float:
    """Length of a strip part: the long side of its minimum-area rectangle."""
    from shapely import MultiPoint, minimum_rotated_rectangle

    rect = np.asarray(minimum_rotated_rectangle(MultiPoint(part.outline)).exterior.coords)[:3]
    sides = np.hypot(*np.diff(rect, axis=0).T)
    return float(sides.max())


BOM_FIELDS = ("id", "colour", "group", "strip", "segment", "length_mm", "area_mm2", "holes", "sheet",
              "x_mm", "y_mm", "rotation_deg")


def bom_rows(parts: Sequence[Part], result: NestResult, groups: Mapping[str, int | str] | None = None) -> list[dict]:
    """One row per part (input order): placement on its sheet (1-based) or blank if unplaced."""
    rows = []
    placed = {p.part_id: p for p in result.placements}
    for part in parts:
        pl = placed.get(part.id)
        rows.append({
            "id": part.id, "colour": part.colour, "group": "" if groups is None else groups.get(part.id, ""),
            "strip": part.strip, "segment": part.segment, "length_mm": f"{centreline_length(part):.1f}",
            "area_mm2": f"{abs(part.area()):.0f}", "holes": int(len(part.holes)),
            "sheet": "" if pl is None else pl.sheet + 1,
            "x_mm": "" if pl is None else f"{pl.dx:.2f}", "y_mm": "" if pl is None else f"{pl.dy:.2f}",
            "rotation_deg": "" if pl is None else f"{pl.rotation:.3f}",
        })
    return rows


def bom_csv(rows: Iterable[dict]) -> str:
    """Rows as CSV text with a fixed header and '\\n' line ends."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=BOM_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()
