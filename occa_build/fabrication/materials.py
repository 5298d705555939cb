"""Sheet materials, cutting machines, and the checks that pair them safely with the parts."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, replace
from typing import Iterable, Literal

import numpy as np

from occa_build.errors import UserError
from occa_build.fabrication.parts import Part

CutterKind = Literal["laser", "knife", "router"]


class MaterialError(UserError):
    """Unknown material, or a material/thickness the catalogue rules out."""


class LaserSafetyError(MaterialError):
    """A chlorinated plastic was sent to a laser without a rated fume system."""


class CutterError(UserError):
    """A part has a feature the chosen cutter cannot make."""


@dataclass(frozen=True)
class Material:
    """One sheet material: density in kg/m^3, thickness range in mm, laser compatibility."""

    name: str
    density: float
    thickness_range: tuple[float, float] = (0.0, float("inf"))
    chlorinated: bool = False
    laser_safe: bool = True
    note: str = ""

    def mass_kg(self, area_mm2: float, thickness_mm: float) -> float:
        """Mass of a sheet area (mm^2) of the given thickness (mm)."""
        return float(area_mm2 * thickness_mm * 1e-9 * self.density)


CATALOGUE: tuple[Material, ...] = (
    Material("PVC", 1400.0, (0.5, 10.0), chlorinated=True, laser_safe=False,
             note="rigid PVC sheet; releases HCl and chlorine when laser cut"),
    Material("PVC foam", 550.0, (1.0, 19.0), chlorinated=True, laser_safe=False,
             note="Forex/Sintra foam board; chlorinated like solid PVC"),
    Material("CPVC", 1550.0, (0.5, 10.0), chlorinated=True, laser_safe=False,
             note="chlorinated PVC"),
    Material("PVDC", 1650.0, (0.1, 3.0), chlorinated=True, laser_safe=False,
             note="polyvinylidene chloride"),
    Material("PP", 905.0, (0.3, 10.0), note="polypropylene; flexible, laser cuts with some melting"),
    Material("PETG", 1270.0, (0.3, 8.0), note="flexible, laser and knife cut cleanly"),
    Material("HDPE", 950.0, (0.5, 12.0), note="melts on a laser; prefer knife or router"),
    Material("polycarbonate", 1200.0, (0.5, 12.0), laser_safe=False,
             note="laser discolours and burns it; use knife or router"),
    Material("acrylic", 1180.0, (1.0, 25.0), note="PMMA; brittle, too stiff to bend into strips"),
    Material("plywood", 600.0, (1.0, 25.0), note="birch ply; thin grades bend"),
    Material("cardboard", 700.0, (0.3, 6.0), note="for mock-ups"),
    Material("aluminium", 2700.0, (0.2, 6.0), laser_safe=False,
             note="needs a fibre laser or router; CO2 lasers reflect off it"),
)
ALIASES = {"pmma": "acrylic", "plexiglas": "acrylic", "perspex": "acrylic", "aluminum": "aluminium",
           "polypropylene": "PP", "pc": "polycarbonate", "forex": "PVC foam", "sintra": "PVC foam",
           "ply": "plywood", "polyvinyl chloride": "PVC"}


def _by_key() -> dict[str, Material]:
    """Catalogue and aliases keyed by lower-case name."""
    table = {m.name.lower(): m for m in CATALOGUE}
    table.update({a: table[n.lower()] for a, n in ALIASES.items()})
    return table


def find_material(name: str, density: float | None = None, thickness: float | None = None) -> Material:
    """Catalogue lookup (case-insensitive) or a user material when its density is given."""
    key = " ".join(name.strip().lower().split())
    known = _by_key().get(key)
    if known is None:
        if density is None:
            close = difflib.get_close_matches(key, sorted(_by_key()), n=1, cutoff=0.5)
            hint = f"; did you mean {_by_key()[close[0]].name!r}?" if close else ""
            names = ", ".join(m.name for m in CATALOGUE)
            raise MaterialError(f"unknown material {name!r}{hint} Known: {names}; "
                                "or give material.density (kg/m^3) for your own material")
        known = Material(name.strip(), float(density))
    elif density is not None:
        known = replace(known, density=float(density))
    if known.density <= 0:
        raise MaterialError(f"material {known.name!r}: density must be positive, got {known.density}")
    if thickness is not None:
        lo, hi = known.thickness_range
        if not lo <= thickness <= hi:
            raise MaterialError(f"{known.name} is not made {thickness:g} mm thick "
                                f"(catalogue range {lo:g}-{hi:g} mm)")
    return known


@dataclass(frozen=True)
class Cutter:
    """A cutting machine: kerf (laser), minimum hole (knife), tool diameter (router), speeds in mm/s."""

    kind: CutterKind = "knife"
    kerf: float = 0.0
    tool_diameter: float = 3.0
    min_hole: float = 2.0
    cut_speed: float = 50.0
    engrave_speed: float = 150.0
    pierce_time: float = 0.5
    fume_extraction_rated: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("laser", "knife", "router"):
            raise CutterError(f"unknown cutter kind {self.kind!r}; use 'laser', 'knife' or 'router'")
        if self.kerf < 0 or self.tool_diameter <= 0 or self.min_hole < 0:
            raise CutterError("cutter kerf/min_hole must be >= 0 and tool_diameter > 0")
        if self.cut_speed <= 0 or self.engrave_speed <= 0 or self.pierce_time < 0:
            raise CutterError("cutter speeds must be positive and pierce_time >= 0")

    @property
    def gap(self) -> float:
        """Material the cut removes between two parts, mm (kerf for lasers, tool for routers)."""
        return {"laser": self.kerf, "knife": 0.0, "router": self.tool_diameter}[self.kind]


def check_safety(material: Material, cutter: Cutter) -> None:
    """Refuse chlorinated plastics (and laser-unsafe sheets) on a laser unless a rated fume system is declared."""
    if cutter.kind != "laser":
        return
    if material.chlorinated and not cutter.fume_extraction_rated:
        raise LaserSafetyError(
            f"{material.name} must not be laser cut: it is a chlorinated plastic that releases hydrogen "
            "chloride and chlorine gas, toxic to people and corrosive to the laser optics and exhaust; "
            "use cutter.kind = 'knife' (or 'router'), or a laser-safe material such as PP or PETG, or "
            "set cutter.fume_extraction_rated = true only if your fume system is rated for chlorinated plastics")
    if not material.laser_safe and not material.chlorinated:
        raise LaserSafetyError(f"{material.name} is not suited to a laser ({material.note}); "
                               "use cutter.kind = 'knife' or 'router'")


def check_holes(parts: Iterable[Part], cutter: Cutter) -> None:
    """Knife cutters cannot make holes below min_hole: name the first offending part."""
    if cutter.kind != "knife":
        return
    for part in parts:
        small = np.flatnonzero(np.asarray(part.hole_diameter, float) < cutter.min_hole)
        if small.size:
            d = float(np.asarray(part.hole_diameter)[small[0]])
            raise CutterError(f"part {part.id}: {small.size} hole(s) of {d:g} mm are smaller than the "
                              f"knife's minimum hole {cutter.min_hole:g} mm; enlarge rivets.diameter "
                              "or use a laser/router")


def drill_mask(part: Part, cutter: Cutter) -> np.ndarray:
    """Holes a router makes as drill points (smaller than or equal to the tool) rather than contours."""
    d = np.asarray(part.hole_diameter, float)
    if cutter.kind != "router":
        return np.zeros(d.shape, bool)
    return d <= cutter.tool_diameter + 1e-9


def router_outline(outline: np.ndarray, tool_diameter: float) -> np.ndarray:
    """Outline with inner (concave) corners rounded to the tool radius, as a router leaves them."""
    from shapely import Polygon, get_coordinates, orient_polygons

    r = 0.5 * tool_diameter
    poly = Polygon(outline).buffer(r, quad_segs=8, join_style="round").buffer(-r, quad_segs=8, join_style="round")
    if poly.geom_type != "Polygon" or poly.is_empty:
        return np.asarray(outline, float)
    ring = get_coordinates(orient_polygons(poly).exterior)[:-1]
    return np.round(ring, 6)


def prepare_parts(parts: Iterable[Part], cutter: Cutter) -> tuple[Part, ...]:
    """Parts as the cutter will make them: hole check for knives, router-rounded inner corners."""
    parts = tuple(parts)
    check_holes(parts, cutter)
    if cutter.kind != "router":
        return parts
    return tuple(replace(p, outline=router_outline(p.outline, cutter.tool_diameter)) for p in parts)
