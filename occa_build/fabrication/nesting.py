"""True-shape nesting of strip parts on sheets: one colour per sheet, rotation only, deterministic."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Iterable, Literal, Sequence

import numpy as np

from occa_build.errors import UserError
from occa_build.fabrication import nest_sparrow
from occa_build.fabrication.nest_geometry import (Profile, candidate_rotations, canonical_pose, make_profile,
                                                  raster_rotations, rotation_matrix, transform)
from occa_build.fabrication.nest_raster import (SCORES, OutOfBudget, RasterGrid, RasterShape, RasterSheet, fill,
                                                first_fit)
from occa_build.fabrication.nest_skyline import SkylineSheet
from occa_build.fabrication.parts import Part

RotationMode = Literal["free", "steps", "locked"]
Progress = Callable[[float, str], None]
Slot = tuple[int, float, np.ndarray]  # item index, class rotation (degrees), class translation
EVALUATIONS_PER_SECOND = 10000
SPACING_EPS = 0.02
RASTER_SHARE = 1.0  # of the budget left to it the raster pass's estimated cost may take for it to run
SKYLINE_COST = (0.0, 0.77, 0.23, 5.7e-5, 4.5e-6)  # budget evaluations per unit of nest_skyline.WORK (fitted, see README)
RASTER_COST = (1.2, 0.14, 9.7, 5.1e-4, 31.0)  # budget evaluations per unit of nest_raster.WORK (fitted, see README)
RASTER_PREP = 60  # budget evaluations per congruence class prepared for the raster pass
RASTER_PROBE = 3  # raster sheets filled before a pass may be given up as unable to beat the best layout
RASTER_CELLS = 64000  # raster cells per sheet (5 mm on a 1000 x 1600 mm sheet)


def raster_cell(spec: "SheetSpec") -> float:
    """Raster cell size, mm: about RASTER_CELLS cells per sheet, never finer than the skyline's columns."""
    return max(spec.resolution, float(np.sqrt(spec.width * spec.height / RASTER_CELLS)))


class NestingError(UserError):
    """The sheet settings leave no room to nest anything."""


@dataclass(frozen=True)
class SheetSpec:
    """Sheet size and nesting rules, mm and degrees; spacing is between parts, kerf is added to it."""

    width: float = 1000.0
    height: float = 1600.0
    margin: float = 10.0
    spacing: float = 5.0
    kerf: float = 0.0
    rotation: RotationMode = "steps"
    rotation_step: float = 15.0
    time_budget: float = 30.0
    resolution: float = 1.0
    compaction: float = 0.0  # seconds more for sparrow to empty sheets (0: off)

    @property
    def gap(self) -> float:
        """Distance the nester keeps between parts."""
        return self.spacing + self.kerf

    def check(self) -> None:
        """Raise NestingError for settings that cannot work."""
        if min(self.width, self.height) - 2 * self.margin <= 0:
            raise NestingError(f"sheet margin {self.margin:g} mm leaves no room on a "
                               f"{self.width:g} x {self.height:g} mm sheet")
        if self.rotation not in ("free", "steps", "locked"):
            raise NestingError(f"sheet.rotation must be 'free', 'steps' or 'locked', not {self.rotation!r}")
        if self.rotation == "steps" and not 0 < self.rotation_step <= 180:
            raise NestingError(f"sheet.rotation_step must be in (0, 180], got {self.rotation_step:g}")
        if self.spacing < 0 or self.kerf < 0 or self.compaction < 0 or self.time_budget <= 0 or self.resolution <= 0:
            raise NestingError("sheet spacing/kerf/compaction must be >= 0, time_budget and resolution > 0")


@dataclass(frozen=True)
class Placement:
    """Where a part goes: sheet index, rotation about the part origin (degrees CCW), then translation."""

    part_id: str
    sheet: int
    rotation: float
    dx: float
    dy: float

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Part-frame points to sheet coordinates."""
        return transform(points, self.rotation, (self.dx, self.dy))


@dataclass(frozen=True)
class SheetLayout:
    """One nested sheet and its fill."""

    index: int
    colour: str
    width: float
    height: float
    placements: tuple[Placement, ...]
    part_area: float

    @property
    def utilisation(self) -> float:
        """Part area over sheet area."""
        return self.part_area / (self.width * self.height)


@dataclass(frozen=True)
class Unplaced:
    """A part that could not be nested, and why."""

    part_id: str
    colour: str
    reason: str


@dataclass(frozen=True)
class NestResult:
    """All sheets (inner colour first), every placement, and the parts left over."""

    sheets: tuple[SheetLayout, ...]
    unplaced: tuple[Unplaced, ...]
    evaluations: int

    @property
    def placements(self) -> tuple[Placement, ...]:
        """Placements of every sheet, sheet by sheet."""
        return tuple(p for s in self.sheets for p in s.placements)

    @property
    def utilisation(self) -> float:
        """Total part area over total sheet area."""
        area = sum(s.width * s.height for s in self.sheets)
        return sum(s.part_area for s in self.sheets) / area if area else 0.0

    def placement_of(self, part_id: str) -> Placement:
        """The placement of one part (KeyError if it was not placed)."""
        for p in self.placements:
            if p.part_id == part_id:
                return p
        raise KeyError(part_id)


def placed_part(part: Part, placement: Placement) -> Part:
    """The part moved onto its sheet (outline, holes and engraving transformed)."""
    return replace(part, outline=placement.apply(part.outline), holes=placement.apply(part.holes),
                   engraving=tuple(placement.apply(e) for e in part.engraving))


def placed_parts(parts: Iterable[Part], result: NestResult) -> dict[int, list[Part]]:
    """Transformed parts per sheet index, in placement order."""
    by_id = {p.id: p for p in parts}
    return {s.index: [placed_part(by_id[pl.part_id], pl) for pl in s.placements] for s in result.sheets}


@dataclass
class _Item:
    """A part prepared for packing: its candidate rotation profiles, shared by its congruence class.

    ``cls`` is the item index of the class's first part, whose outline the profiles describe; this
    part is that one turned by ``delta`` degrees about the centroids (``centre`` is its own).
    """

    index: int
    part: Part
    area: float
    length: float
    bend: float
    profiles: list[Profile]
    cls: int = -1
    delta: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def placement(self, rep: "_Item", sheet: int, rotation: float, offset: np.ndarray) -> Placement:
        """Where this part goes when its class's first part would sit at ``rotation``, ``offset``."""
        turn = (rotation - self.delta) % 360.0
        at = rotation_matrix(rotation) @ rep.centre + offset - rotation_matrix(turn) @ self.centre
        return Placement(self.part.id, sheet, float(turn), float(at[0]), float(at[1]))


ANGLE_RES = 1e-4  # degrees: congruent parts in 'steps'/'locked' mode share a class only on the same grid


def _residue(angle: float, period: float | None) -> int:
    """Where a canonical angle falls on the rotation grid: parts share a class only on the same spot."""
    if not period:
        return 0
    return int(round((angle % period) / ANGLE_RES)) % int(round(period / ANGLE_RES))


def _prepare(parts: Sequence[Part], spec: SheetSpec, u_axis: int) -> tuple[list[_Item], list[Unplaced]]:
    """Profiles for every part at its candidate rotations; parts that fit no rotation are reported."""
    from shapely import Polygon, get_coordinates

    usable = (max(spec.width, spec.height) - 2 * spec.margin, min(spec.width, spec.height) - 2 * spec.margin)
    if u_axis == 0:
        usable = (spec.width - 2 * spec.margin, spec.height - 2 * spec.margin)
    else:
        usable = (spec.height - 2 * spec.margin, spec.width - 2 * spec.margin)
    gap = spec.gap + SPACING_EPS
    period = {"steps": spec.rotation_step, "locked": 180.0}.get(spec.rotation)
    items: list[_Item] = []
    bad: list[Unplaced] = []
    classes: dict[tuple[bytes, int], tuple[_Item | None, float]] = {}
    for i, part in enumerate(parts):
        outline = np.asarray(part.outline, float)
        poly = Polygon(outline)
        if len(outline) < 3 or not poly.is_valid or poly.area <= 0:
            bad.append(Unplaced(part.id, part.colour, "outline is not a simple counter-clockwise polygon"))
            continue
        pose = canonical_pose(outline)
        key = None if pose is None else (pose[0], _residue(pose[1], period))
        if key in classes:
            rep, rep_angle = classes[key]
            if rep is None:
                bad.append(_too_big(part, outline, usable))
                continue
            delta = (pose[1] - rep_angle) % 360.0
            if period:
                delta = (period * round(delta / period)) % 360.0
            items.append(_Item(i, part, float(poly.area), rep.length, rep.bend, rep.profiles, rep.cls, delta,
                               pose[2]))
            continue
        dilated = get_coordinates(poly.buffer(gap, quad_segs=16).exterior)[:-1] if gap > 0 else outline
        rots = candidate_rotations(outline, spec.rotation, spec.rotation_step, u_axis, usable,
                                   fine=spec.rotation != "locked")
        if not rots:
            bad.append(_too_big(part, outline, usable))
            if key is not None:
                classes[key] = (None, 0.0)
            continue
        profiles = [make_profile(outline, dilated, r, u_axis, spec.resolution, t) for r, t in rots]
        length = max(p.u_extent for p in profiles)
        along = [p for p in profiles if p.tier == 0] or profiles
        sagitta = min(p.v_extent for p in along) - poly.area / max(length, 1e-9)
        item = _Item(i, part, float(poly.area), length, float(8 * sagitta / max(length, 1e-9) ** 2), profiles,
                     len(items), 0.0, outline.mean(axis=0))
        items.append(item)
        if key is not None:
            classes[key] = (item, pose[1])
    return items, bad


def _too_big(part: Part, outline: np.ndarray, usable: tuple[float, float]) -> Unplaced:
    ext = outline.max(axis=0) - outline.min(axis=0)
    return Unplaced(part.id, part.colour,
                    f"does not fit the usable {usable[1]:g} x {usable[0]:g} mm sheet area at any allowed rotation "
                    f"(part spans about {max(ext):.0f} mm); split it or use larger sheets")


def _pack(items: list[_Item], order: Sequence[int], spec: SheetSpec, u_axis: int, gap_weight: float,
          window: int = 6, kit: "_RasterKit | None" = None, cap: float | None = None) -> tuple[list[list[Slot]], float]:
    """Fill skyline sheets one by one, in ``order``; with a raster ``kit``, each full sheet's pockets
    are then filled from the parts left (``_RasterKit.pockets``). Returns the sheets and the
    evaluations spent; raises OutOfBudget, with what it spent, once that passes ``cap``."""
    sheets: list[list[Slot]] = []
    spent = 0.0
    remaining = list(order)
    while remaining:
        left = None if cap is None else cap - spent
        try:
            sheet, remaining, ev = _skyline_fill(items, remaining, spec, u_axis, gap_weight, window, left)
            spent += ev
            slots = [(i, float(prof.rotation), off) for i, prof, off in sheet.items]
            if kit is not None and remaining:
                slots, remaining, ev = kit.pockets(slots, remaining, None if cap is None else cap - spent)
                spent += ev
        except OutOfBudget as stop:
            raise OutOfBudget(spent + stop.spent) from None
        sheets.append(slots)
    return sheets, spent


def _skyline_fill(items: list[_Item], remaining: list[int], spec: SheetSpec, u_axis: int, gap_weight: float,
                  window: int = 6, cap: float | None = None) -> tuple[SkylineSheet, list[int], float]:
    """One skyline sheet; each step places the best of the next ``window`` fitting parts. Returns the
    sheet, the parts left (in order) and the evaluations spent (its searches' work priced by
    SKYLINE_COST); raises OutOfBudget, with what it spent, once that passes ``cap``."""
    gap = spec.gap + SPACING_EPS
    length = spec.height if u_axis == 1 else spec.width
    depth = spec.width if u_axis == 1 else spec.height
    columns = int(np.floor((length - 2 * spec.margin + 2 * gap) / spec.resolution + 1e-9))
    sheet = SkylineSheet(columns, spec.resolution, spec.margin - gap, spec.margin - gap,
                         depth - spec.margin, u_axis, spec.margin, length - spec.margin, gap, gap_weight)
    left = list(remaining)
    price = np.asarray(SKYLINE_COST)
    dead: set[int] = set()  # congruence classes that no longer fit this sheet
    while left:
        found = []
        seen: set[int] = set()
        for pos, i in enumerate(left):
            c = items[i].cls
            if c in dead or c in seen:
                continue
            spot = sheet.best(items[i].profiles)
            if cap is not None and (spent := float(sheet.work @ price)) > cap:
                raise OutOfBudget(spent)
            if spot is None:
                dead.add(c)
            else:
                seen.add(c)
                found.append((spot.score, pos, i, spot))
                if len(found) >= window:
                    break
        if not found:
            break
        _, pos, i, spot = min(found, key=lambda f: (f[0], f[1]))
        sheet.place(i, spot)
        del left[pos]
    if not sheet.items:
        raise AssertionError(f"part {items[left[0]].part.id} fits no empty sheet")
    return sheet, left, float(sheet.work @ price)


STALL_LIMIT = 200  # local-search moves without one sheet fewer before giving up (deterministic)


def _orders(items: list[_Item]) -> list[list[int]]:
    """Deterministic starting orders: largest first, flattest first (curvature bands), longest first."""
    idx = list(range(len(items)))
    by_len = sorted(idx, key=lambda i: (-round(items[i].length, 3), -items[i].area, items[i].part.id))
    by_area = sorted(idx, key=lambda i: (-round(items[i].area, 1), items[i].part.id))
    bands = np.quantile([it.bend for it in items], [0.25, 0.5, 0.75]) if items else []
    by_bend = sorted(idx, key=lambda i: (int(np.searchsorted(bands, items[i].bend)), -round(items[i].length, 3),
                                         items[i].part.id))
    return [by_area, by_bend, by_len]


@dataclass
class _RasterKit:
    """A colour's raster grid and every congruence class's rotation masks, made once and shared by
    the raster pass, the pocket fill and the repacking of the last sheets."""

    items: list[_Item]
    grid: RasterGrid
    shapes: dict[int, RasterShape]

    @classmethod
    def make(cls, items: list[_Item], spec: SheetSpec, u_axis: int) -> "_RasterKit":
        gap = spec.gap + SPACING_EPS
        grid = RasterGrid.make(spec.width, spec.height, spec.margin, gap, raster_cell(spec), u_axis)
        shapes = {c: RasterShape.make(items[c].part.outline,
                                      raster_rotations(items[c].part.outline, spec.rotation, spec.rotation_step, u_axis),
                                      grid, gap) for c in sorted({it.cls for it in items})}
        return cls(items, grid, shapes)

    @staticmethod
    def cost(items: list[_Item]) -> int:
        """Budget evaluations that making the kit is charged."""
        return len({it.cls for it in items}) * RASTER_PREP

    @property
    def complete(self) -> bool:
        """Whether every class has a raster rotation (a part that fits only at an angle the raster
        does not try leaves the raster out)."""
        return all(s.rotations for s in self.shapes.values())

    @property
    def classes(self) -> list[int]:
        return [it.cls for it in self.items]

    def outline_at(self, i: int, rotation: float, offset: np.ndarray) -> np.ndarray:
        return outline_of(self.items, i, rotation, offset)

    def pockets(self, slots: list[Slot], left: list[int], cap: float | None = None) -> tuple[list[Slot], list[int], float]:
        """A full sheet's free pockets (the inside of a bend, say, which a skyline cannot reach)
        filled first-fit from ``left``, largest first: the sheet's slots, the parts left in their
        order and the evaluations spent; raises OutOfBudget rather than spend more than ``cap``."""
        sheet = RasterSheet(self.grid)
        for i, rotation, off in slots:
            sheet.place(i, rotation, self.outline_at(i, rotation, off), off)
        order = sorted(left, key=lambda i: (-round(self.items[i].area, 1), self.items[i].part.id))
        rest, spent = fill(sheet, order, self.shapes, self.classes, self.outline_at, SCORES[0], RASTER_COST, cap)
        kept = set(rest)
        return [(i, float(r), off) for i, r, off in sheet.items], [i for i in left if i in kept], spent

    def first_fit(self, order: Sequence[int], rules: Sequence[str], cap: float | None = None,
                  progress: Callable[[int, float], None] | None = None,
                  bound: int | None = None, afford: Callable[[np.ndarray], int] | None = None
                  ) -> tuple[list[list[Slot]] | None, float]:
        """Raster first-fit sheets of the parts in ``order`` (see ``first_fit``, ``afford`` too): the
        sheets, None when the run passes ``cap`` or, at the mean fill of its first sheets, needs no
        fewer than ``bound`` sheets, and the evaluations spent."""
        areas = [it.area for it in self.items]

        def hopeless(sheets: list[RasterSheet], left: list[int]) -> bool:
            if bound is None or len(sheets) < RASTER_PROBE:
                return False
            filled = sum(areas[i] for s in sheets for i, _, _ in s.items)
            return len(sheets) * (1 + sum(areas[i] for i in left) / max(filled, 1e-9)) > bound - 0.5

        sheets, spent = first_fit(order, self.shapes, self.classes, areas, self.outline_at, self.grid, rules,
                                  RASTER_COST, cap, progress, hopeless, afford)
        slots = None if sheets is None else [[(i, float(r), off) for i, r, off in sh.items] for sh in sheets]
        return slots, spent


def _raster(items: list[_Item], spec: SheetSpec, u_axis: int, budget: int,
            progress: Callable[[float, int], None] | None = None,
            kit: _RasterKit | None = None, bound: int | None = None) -> tuple[list[list[Slot]] | None, int]:
    """One raster first-fit pass, largest parts first, each sheet filled by as many score rules as
    ``RASTER_SHARE`` of the budget affords by estimate (each sheet at the cost of the first one's
    fill by the first rule, for as many sheets as the ``bound``, else as the parts' area needs at
    least): the sheets and the evaluations spent. The
    sheets are None when not even one rule is affordable, when the pass runs over the budget or
    (never expected) when the exact check finds its layout too tight. ``progress(spent, sheets)``
    follows it sheet by sheet. A ``kit`` made beforehand is used, and its cost not charged again. With
    a ``bound`` (the sheets of the best layout so far), a pass that will not beat it is given up."""
    usable = (spec.width - 2 * spec.margin) * (spec.height - 2 * spec.margin)
    sheets = bound if bound is not None else max(1.0, np.ceil(sum(it.area for it in items) / usable))
    prep = 0 if kit is not None else _RasterKit.cost(items)
    if len(items) < 2 or prep >= RASTER_SHARE * budget:
        return None, 0

    def afford(work: np.ndarray) -> int:
        per_rule = float(work @ np.asarray(RASTER_COST)) * sheets
        return int(np.clip((RASTER_SHARE * budget - prep) // max(per_rule, 1.0), 0, len(SCORES)))

    kit = kit or _RasterKit.make(items, spec, u_axis)
    if not kit.complete:
        return None, prep
    order = sorted(range(len(items)), key=lambda i: (-round(items[i].area, 1), items[i].part.id))
    slots, used = kit.first_fit(order, SCORES, budget - prep,
                                None if progress is None else lambda n, work: progress(prep + work, n),
                                bound, afford)
    spent = prep + int(used)
    if slots is None:
        return None, spent
    return (slots if _spaced(items, slots, spec) else None), spent


def _spaced(items: list[_Item], sheets: list[list[Slot]], spec: SheetSpec) -> bool:
    """Exact check of a layout: parts inside the margins and at least the spacing apart."""
    from shapely import Polygon, STRtree

    lo = np.array([spec.margin, spec.margin]) - 1e-6
    hi = np.array([spec.width, spec.height]) - spec.margin + 1e-6
    for slots in sheets:
        polys = []
        for i, r, off in slots:
            pts = outline_of(items, i, r, off)
            if (pts.min(axis=0) < lo).any() or (pts.max(axis=0) > hi).any():
                return False
            polys.append(Polygon(pts))
        a, b = STRtree(polys).query(polys, predicate="dwithin", distance=spec.gap - 1e-6)
        if np.any(a != b):
            return False
    return True


def outline_of(items: list[_Item], i: int, rotation: float, offset: np.ndarray) -> np.ndarray:
    """Part i's outline in sheet coordinates when its class's first part sits at ``rotation``, ``offset``."""
    return items[i].placement(items[items[i].cls], 0, rotation, offset).apply(items[i].part.outline)


def _cost(sheets: list[list[Slot]], items: list[_Item]) -> tuple[int, float]:
    """Fewer sheets first, then fuller early sheets (emptier last sheet)."""
    fills = np.array([sum(items[i].area for i, _, _ in s) for s in sheets])
    return len(sheets), -float(np.sum(fills ** 2)) / max(1.0, float(np.sum(fills)) ** 2)


def _sheets(n: int) -> str:
    return f"{n} sheet" if n == 1 else f"{n} sheets"


TAIL_SIZES = (2, 3, 4, 6, 8)  # how many of the emptiest sheets are repacked together, smallest first
KIT_SHARE = 0.25  # of a colour's budget that making the raster kit may take for it to be made
POCKET_COST = 2.2  # a skyline pass with pocket filling costs about this many plain passes (Occa: 2.1 to 2.4)


def _repack_tail(items: list[_Item], sheets: list[list[Slot]], spec: SheetSpec, u_axis: int, kit: _RasterKit,
                 variants: Sequence[tuple[Sequence[int], float]], cap: float, patterns: "_Patterns | None" = None,
                 progress: Callable[[float, int], None] | None = None) -> tuple[list[list[Slot]], float]:
    """Fewer sheets for the emptiest ones. The parts of the k emptiest sheets (k from TAIL_SIZES)
    are packed again, by a raster first-fit and by a skyline pass with pocket filling for each
    (order, gap weight) of ``variants``; the best repack that needs fewer than k sheets replaces
    them (fullest first, after the others) and k starts again from the smallest. Returns the sheets
    and the evaluations spent; stops rather than spend more than ``cap``."""
    sheets = list(sheets)
    spent = 0.0
    step = 0
    while step < len(TAIL_SIZES) and TAIL_SIZES[step] <= len(sheets):
        k = TAIL_SIZES[step]
        fills = [sum(items[i].area for i, _, _ in s) for s in sheets]
        low = set(np.argsort(fills, kind="stable")[:k].tolist())
        pool = [i for j in sorted(low) for i, _, _ in sheets[j]]
        member = set(pool)
        found: list[list[Slot]] | None = None
        try:
            order = sorted(pool, key=lambda i: (-round(items[i].area, 1), items[i].part.id))
            found, ev = kit.first_fit(order, SCORES[:1], cap - spent)
            spent += ev
            if found is None:
                break
            if patterns is not None:
                patterns.add(found)
            for order, weight in variants:
                packed, ev = _pack(items, [i for i in order if i in member], spec, u_axis, weight, kit=kit,
                                   cap=cap - spent)
                spent += ev
                if patterns is not None:
                    patterns.add(packed)
                if _cost(packed, items) < _cost(found, items):
                    found = packed
        except OutOfBudget as stop:
            spent += stop.spent
            break
        finally:
            if progress:
                progress(spent, len(sheets))
        if len(found) < k and _spaced(items, found, spec):
            found.sort(key=lambda s: -sum(items[i].area for i, _, _ in s))
            sheets = [s for j, s in enumerate(sheets) if j not in low] + found
            step = 0
        else:
            step += 1
    return sheets, spent


SPARROW_CALL = 2200  # budget evaluations per part of a sparrow attempt (its time grows with them; Occa: 0.36 s a part)
PROBE_CALL = 40  # budget evaluations per part squared for sparrow's first, greedy layout alone (its time grows so)
REPORT_CALL = 18  # budget evaluations per progress report of an attempt stopped at its first fit (Occa: 1.8 ms each)
SPARROW_GRID = 5.0  # degrees between the angles sparrow may try in 'free' rotation
ELIM_CANDIDATES = 6  # emptiest sheets that the elimination tries to empty
ELIM_MOVES = 12  # moves tried for each of their parts before the sheet is given up
ELIM_SWAPS = 2  # smaller parts of another sheet (largest first) whose place a part may take
ELIM_SWAP_TARGETS = 4  # emptiest sheets tried for a part that gave up its place
RECOMBINE_SHARE = 0.35  # of the compaction budget kept from the elimination for the recombination


class _Sparrow:
    """Whole sheets laid out afresh by sparrow, in the sheet frame: its strip runs along the sheet's
    long usable side (u) and is as wide as the short one."""

    def __init__(self, items: list[_Item], spec: SheetSpec, u_axis: int) -> None:
        self.items, self.spec = items, spec
        usable = (spec.width - 2 * spec.margin, spec.height - 2 * spec.margin)
        self.strip = (usable[u_axis], usable[1 - u_axis])
        self.turn = 90.0 if u_axis == 1 else 0.0  # strip x runs along sheet y
        self.origin = np.array([spec.margin + usable[0], spec.margin] if u_axis == 1 else [spec.margin, spec.margin])
        self.angles: dict[int, list[float]] = {}

    def _angles(self, i: int, now: float) -> list[float]:
        """Strip-frame angles part i may take: the rotation rule's (a SPARROW_GRID grid when free),
        the angles that lay it along or across the sheet, and where it is now."""
        it = self.items[i]
        if i not in self.angles:
            spec = self.spec
            if spec.rotation == "locked":
                sheet = [0.0, 180.0]
            elif spec.rotation == "steps":
                sheet = list(np.arange(0.0, 360.0 - 1e-9, spec.rotation_step))
            else:
                own = [(p.rotation - it.delta) % 360.0 for p in self.items[it.cls].profiles]
                sheet = [*np.arange(0.0, 360.0 - 1e-9, SPARROW_GRID), *own]
            self.angles[i] = [a - self.turn for a in sheet]
        return nest_sparrow.strip_orientations(it.part.outline, [*self.angles[i], now - self.turn], self.strip)

    def attempt(self, slots: list[Slot], extra: int) -> tuple[list[int], list[list[float]], float]:
        """The parts of an attempt to add part ``extra`` to a sheet, their strip angles and its cost
        in budget evaluations (sparrow's time grows with the parts)."""
        turns = {i: (r - self.items[i].delta) % 360.0 for i, r, _ in slots}
        members = [i for i, _, _ in slots] + [extra]
        oris = [self._angles(i, turns.get(i, self.turn)) for i in members]
        return members, oris, float(SPARROW_CALL * len(members))

    def sheet(self, members: list[int], oris: list[list[float]], probe: bool = False
              ) -> tuple[float, list[Slot] | None, int | None]:
        """The strip length sparrow needs for parts ``members`` at strip angles ``oris`` over the
        sheet's (inf when some part has no angle), their slots when they fit the sheet, and, for a
        full attempt, which stops at its first layout that fits, sparrow's progress reports up to
        that layout (None when it ran to its end: see ``nest_sparrow.first_fit``). A ``probe`` is
        sparrow's first, greedy layout alone (``nest_sparrow.greedy``)."""
        if not all(oris):
            return float("inf"), None, None
        outlines, gap = [self.items[i].part.outline for i in members], self.spec.gap + SPACING_EPS
        if probe:
            (needed, poses), reports = nest_sparrow.greedy(outlines, oris, self.strip, gap), None
        else:
            needed, poses, reports = nest_sparrow.first_fit(outlines, oris, self.strip, gap)
        if poses is None:
            return needed, None, reports
        out = []
        lift = rotation_matrix(self.turn)
        for i, (theta, t) in zip(members, poses):
            it = self.items[i]
            turn = (theta + self.turn) % 360.0
            at = lift @ t + self.origin
            rotation = (turn + it.delta) % 360.0
            off = at + rotation_matrix(turn) @ it.centre - rotation_matrix(rotation) @ self.items[it.cls].centre
            out.append((i, rotation, off))
        return needed, (out if _spaced(self.items, [out], self.spec) else None), reports


class _Joiner:
    """Sheets laid out afresh with one more part: by the raster kit's first-fit in the sheet's free
    space when it has room as it is laid out (a sparrow layout leaves its free space in one piece
    at the far end, and a move is often that easy), else by sparrow. Counts the evaluations spent
    and raises OutOfBudget rather than pass ``cap`` (see SPARROW_CALL); a failed attempt is not
    tried again. Every layout it makes joins ``patterns``."""

    def __init__(self, items: list[_Item], spec: SheetSpec, u_axis: int, cap: float, kit: _RasterKit | None,
                 patterns: "_Patterns | None" = None, progress: Callable[[float], None] | None = None) -> None:
        self.items, self.spec, self.cap, self.kit, self.patterns = items, spec, cap, kit, patterns
        self.sparrow = _Sparrow(items, spec, u_axis)
        self.progress = progress
        self.spent = 0.0
        self.failed: set[tuple[frozenset[int], int]] = set()
        self.probes: dict[tuple[frozenset[int], int], tuple[float, list[Slot] | None]] = {}

    def join(self, slots: list[Slot], i: int) -> list[Slot] | None:
        """Sheet ``slots`` laid out afresh with part i, or None."""
        key = self._key(slots, i)
        if key in self.failed:
            return None
        return self.probed(slots, i) or self.fit(slots, i) or self.relay(slots, i)

    def fit(self, slots: list[Slot], i: int) -> list[Slot] | None:
        """Sheet ``slots`` with part i in its free space as it is laid out (raster first-fit), or None."""
        if self.kit is None:
            return None
        try:
            placed, left, ev = self.kit.pockets(slots, [i], self.cap - self.spent)
        except OutOfBudget:
            raise OutOfBudget(self.spent) from None
        self.spent += ev
        return placed if not left and _spaced(self.items, [placed], self.spec) else None

    def relay(self, slots: list[Slot], i: int) -> list[Slot] | None:
        """Sheet ``slots`` laid out afresh by sparrow with part i, or None."""
        key = self._key(slots, i)
        if key in self.failed:
            return None
        members, oris, cost = self.sparrow.attempt(slots, i)
        self._charge(cost)
        _, laid, reports = self.sparrow.sheet(members, oris)
        if reports is not None:  # stopped at its first fit: charged for the work up to it
            self.spent -= cost - min(cost, PROBE_CALL * len(members) ** 2 + REPORT_CALL * reports)
        if laid is None:
            self.failed.add(key)
        elif self.patterns is not None:
            self.patterns.add([laid])
        return laid

    def probe(self, slots: list[Slot], i: int) -> tuple[float, list[Slot] | None]:
        """Sparrow's first layout of sheet ``slots`` with part i, before any search: the length it
        needs over the sheet's, and the sheet if that fits (see PROBE_CALL)."""
        key = self._key(slots, i)
        if key not in self.probes:
            members, oris, _ = self.sparrow.attempt(slots, i)
            self._charge(float(PROBE_CALL * len(members) ** 2))
            self.probes[key] = self.sparrow.sheet(members, oris, probe=True)[:2]
            if self.probes[key][1] is not None and self.patterns is not None:
                self.patterns.add([self.probes[key][1]])
        return self.probes[key]

    def rank(self, sheets: list[list[Slot]], i: int) -> list[int]:
        """Indices of ``sheets`` in the order to try part i on them: those whose first sparrow
        layout with it fits (``probe``) first, then shortest first layout first."""
        probes = [self.probe(s, i) for s in sheets]
        return sorted(range(len(sheets)),
                      key=lambda k: (0, 0.0, k) if probes[k][1] is not None else (1, probes[k][0], k))

    def settle(self, sheets: list[list[Slot]], i: int) -> tuple[int, list[Slot]] | None:
        """The first of ``sheets`` in ``rank`` order that a probe or a full attempt lays out with
        part i, or None."""
        for k in self.rank(sheets, i):
            if (laid := self.probed(sheets[k], i) or self.relay(sheets[k], i)) is not None:
                return k, laid
        return None

    def probed(self, slots: list[Slot], i: int) -> list[Slot] | None:
        """Sheet ``slots`` with part i as its probe laid it out, if one did."""
        return self.probes.get(self._key(slots, i), (0.0, None))[1]

    @staticmethod
    def _key(slots: list[Slot], i: int) -> tuple[frozenset[int], int]:
        """What identifies an attempt: the sheet's parts and the part to add."""
        return frozenset(k for k, _, _ in slots), i

    def _charge(self, cost: float) -> None:
        if self.spent + cost > self.cap:
            raise OutOfBudget(self.spent)
        self.spent += cost
        if self.progress:
            self.progress(self.spent)


def _eliminate(items: list[_Item], sheets: list[list[Slot]], joiner: _Joiner,
               progress: Callable[[float, int], None] | None = None) -> list[list[Slot]]:
    """One sheet fewer, again and again. Each part of one of the ELIM_CANDIDATES emptiest sheets
    (those whose largest part is smallest first: the likeliest to empty), largest part first, takes
    the first of its ELIM_MOVES likeliest moves that the ``joiner`` can lay out: joining another
    sheet, or a swap, taking the place of a smaller part of another sheet, which in turn joins one
    of the ELIM_SWAP_TARGETS emptiest sheets left. Moves are tried emptiest outcome first (a swap
    counts its fuller sheet); once one fails, the rest in ``_Joiner.rank`` order, by sparrow's first
    layouts. A sheet whose parts all find a place is dropped; otherwise nothing it
    tried is kept. Returns the sheets; stops when the joiner's budget runs out."""
    spec = joiner.spec
    usable = (spec.width - 2 * spec.margin) * (spec.height - 2 * spec.margin)
    sheets = list(sheets)
    if progress:
        joiner.progress = lambda used: progress(used, len(sheets))

    def fill(slots: list[Slot]) -> float:
        return sum(items[i].area for i, _, _ in slots)

    join = joiner.join

    def moves(i: int, now: dict[int, list[Slot]]) -> list[tuple[int, int | None]]:
        """Part i's likeliest moves into the sheets ``now``: (sheet, None) to join it, or (sheet,
        part) to take that part's place there."""
        area = items[i].area
        fills = {j: fill(s) for j, s in now.items()}
        found = []
        for j, slots in now.items():
            if fills[j] + area <= usable:
                found.append((fills[j] + area, j, -1))
            emptiest = min((fills[k] for k in now if k != j), default=np.inf)
            smaller = sorted((q for q, _, _ in slots if items[q].area < area and items[q].cls != items[i].cls),
                             key=lambda q: (-round(items[q].area, 1), items[q].part.id))[:ELIM_SWAPS]
            for q in smaller:
                after = max(fills[j] - items[q].area + area, emptiest + items[q].area)
                if after <= usable:
                    found.append((after, j, q))
        found.sort(key=lambda m: (round(m[0], 1), m[1], m[2]))
        return [(j, None if q < 0 else q) for _, j, q in found[:ELIM_MOVES]]

    def emptied(e: int) -> dict[int, list[Slot]] | None:
        """The other sheets' new layouts once every part of sheet ``e`` has found a place, or None."""
        trial: dict[int, list[Slot]] = {}
        for i in sorted((i for i, _, _ in sheets[e]), key=lambda i: (-round(items[i].area, 1), items[i].part.id)):
            now = {j: trial.get(j, s) for j, s in enumerate(sheets) if j != e}
            def base(j: int, q: int | None) -> list[Slot]:
                return now[j] if q is None else [s for s in now[j] if s[0] != q]

            queue, ranked = moves(i, now), False
            while queue:
                j, q = queue.pop(0)
                laid = join(base(j, q), i)
                if laid is None:
                    if not ranked and queue:
                        ranked = True
                        order = joiner.rank([base(*m) for m in queue], i)
                        queue = [queue[k] for k in order]
                    continue
                if q is None:
                    trial[j] = laid
                    break
                left = {k: s for k, s in now.items() if k != j}
                homes = sorted((k for k in left if fill(left[k]) + items[q].area <= usable),
                               key=lambda k: (round(fill(left[k]), 1), k))[:ELIM_SWAP_TARGETS]
                home = next(((k, put) for k in homes if (put := join(left[k], q)) is not None), None)
                if home is not None:
                    trial[j], trial[home[0]] = laid, home[1]
                    break
            else:
                return None
        return trial

    try:
        while len(sheets) > 1:
            fills = [fill(s) for s in sheets]
            emptiest = np.argsort(fills, kind="stable")[:ELIM_CANDIDATES].tolist()
            largest = {e: max(items[i].area for i, _, _ in sheets[e]) for e in emptiest}
            for e in sorted(emptiest, key=lambda e: (round(largest[e], 1), fills[e], e)):
                trial = emptied(e)
                if trial is not None:
                    sheets = [trial.get(j, s) for j, s in enumerate(sheets) if j != e]
                    break
            else:
                break
    except OutOfBudget:
        pass
    return sheets


class _Patterns:
    """Every sheet layout the stages made, one per multiset of congruence classes (the first made);
    a pool that does not ``keep`` them (no compaction will recombine them) stays empty."""

    def __init__(self, items: list[_Item], keep: bool = True) -> None:
        self.items, self.keep = items, keep
        self.layouts: dict[tuple[tuple[int, int], ...], list[Slot]] = {}

    def key(self, slots: list[Slot]) -> tuple[tuple[int, int], ...]:
        classes = sorted(self.items[i].cls for i, _, _ in slots)
        return tuple((c, classes.count(c)) for c in sorted(set(classes)))

    def add(self, sheets: Iterable[list[Slot]] | None) -> None:
        if not self.keep:
            return
        for slots in sheets or ():
            if slots:
                self.layouts.setdefault(self.key(slots), list(slots))

    def drop(self, key: tuple[tuple[int, int], ...]) -> None:
        self.layouts.pop(key, None)


RECOMBINE_ROUNDS = 4  # integer programs per sheet count: each holds one more class the last could not place
RECOMBINE_HOMES = 12  # emptiest sheets sparrow tries for a part the chosen layouts leave out
RECOMBINE_PATTERNS = 2000  # fullest layouts the integer program chooses from (Occa: 100 to 200 per colour)
RECOMBINE_COST = 5000.0  # budget evaluations charged per integer program (Occa: 0.01 to 0.4 s each)


def _recombine(items: list[_Item], sheets: list[list[Slot]], patterns: _Patterns, joiner: _Joiner,
               progress: Callable[[float, int], None] | None = None) -> list[list[Slot]]:
    """One sheet fewer from the layouts already made: of every layout in ``patterns``, the n - 1
    that hold the most part area (``nest_cover.max_cover``; a part twice held keeps one place),
    with the parts they leave out joined to their emptiest sheets by the ``joiner``, largest part
    first: first-fit on any sheet with room, else sparrow on the RECOMBINE_HOMES emptiest, where
    its first layout fits or, failing that, shortest first layout first (``_Joiner.settle``). A part
    that finds no room is held by the next integer program (RECOMBINE_ROUNDS per sheet count).
    Again with n - 2 after a success; returns the sheets, stopping when the joiner's budget runs
    out."""
    from occa_build.fabrication.nest_cover import max_cover

    spec = joiner.spec
    usable = (spec.width - 2 * spec.margin) * (spec.height - 2 * spec.margin)
    members: dict[int, list[int]] = {}
    for i, it in enumerate(items):
        members.setdefault(it.cls, []).append(i)
    demand = {c: len(v) for c, v in members.items()}
    weight = {c: (items[c].area / usable) ** 2 for c in members}
    total = sum(it.area for it in items)

    def fill(slots: list[Slot]) -> float:
        return sum(items[i].area for i, _, _ in slots)

    def attempt(n: int, held: frozenset[int]) -> tuple[list[list[Slot]] | None, int | None]:
        """n sheets holding every part, or None and the class of the part that found no room (-1
        when a chosen layout failed the exact check and left the pool; None when none was chosen)."""
        keys = list(patterns.layouts)
        if len(keys) > RECOMBINE_PATTERNS:
            keys = sorted(keys, key=lambda k: -fill(patterns.layouts[k]))[:RECOMBINE_PATTERNS]
        if joiner.spent + RECOMBINE_COST > joiner.cap:
            raise OutOfBudget(joiner.spent)
        joiner.spent += RECOMBINE_COST
        chosen = max_cover([dict(k) for k in keys], demand, weight, n, held,
                           [(fill(patterns.layouts[k]) / usable) ** 2 for k in keys])
        if chosen is None:
            return None, None
        free = {c: list(v) for c, v in members.items()}
        out = []
        for p in chosen:
            slots = [(free[items[i].cls].pop(0), r, off) for i, r, off in patterns.layouts[keys[p]]
                     if free[items[i].cls]]
            if not _spaced(items, [slots], spec):
                patterns.drop(keys[p])
                return None, -1
            out.append(slots)
        for i in sorted((i for v in free.values() for i in v), key=lambda i: (-round(items[i].area, 1), items[i].part.id)):
            homes = sorted((k for k in range(len(out)) if fill(out[k]) + items[i].area <= usable),
                           key=lambda k: (round(fill(out[k]), 1), k))
            home = next(((k, laid) for k in homes if (laid := joiner.fit(out[k], i)) is not None), None)
            if home is None and (found := joiner.settle([out[k] for k in homes[:RECOMBINE_HOMES]], i)):
                home = (homes[found[0]], found[1])
            if home is None:
                return None, items[i].cls
            out[home[0]] = home[1]
        return out, None

    sheets = list(sheets)
    if progress:
        joiner.progress = lambda used: progress(used, len(sheets))
    try:
        while len(sheets) > 1 and total <= (len(sheets) - 1) * usable:
            held: frozenset[int] = frozenset()
            for _ in range(RECOMBINE_ROUNDS):
                fewer, stuck = attempt(len(sheets) - 1, held)
                if fewer is not None or stuck is None:
                    break
                held = held | {stuck} if stuck >= 0 else held
            if fewer is None:
                break
            sheets = sorted(fewer, key=lambda s: (-round(fill(s), 1), min(items[i].part.id for i, _, _ in s)))
            patterns.add(sheets)
            if progress:
                progress(joiner.spent, len(sheets))
    except OutOfBudget:
        pass
    return sheets


def _nest_colour(parts: Sequence[Part], spec: SheetSpec, budget: int, progress: Progress | None,
                 label: str, compaction: int = 0) -> tuple[list[list[Slot]], list[_Item], list[Unplaced], int]:
    """Best packing of one colour within an evaluation budget, in stages that each run only if the
    rest of the budget affords them: a skyline pass (which always runs); a raster first-fit pass,
    given up once it will not beat it; skyline passes at more gap weights and in more orders (each
    order at every weight before the next order), leaving room for the next stage; the best pass
    again with its sheets' pockets filled; the emptiest sheets of the best layout so far repacked
    together; a local search over skyline orders with what is left. The
    raster stages (the raster pass, pocket filling, repacking) are not charged for the first pass,
    so a colour spends at most its budget plus that pass. With a ``compaction`` budget, sheets are
    then emptied by sparrow (``_eliminate``) and the layouts made so far recombined
    (``_recombine``). The cheapest layout wins."""
    u_axis = 1 if spec.height >= spec.width else 0
    items, bad = _prepare(parts, spec, u_axis)
    if not items:
        return [], items, bad, 0

    def report(stage: str, used: float, n: int) -> None:
        if progress:
            progress(min(1.0, used / (budget + compaction)), f"{label}{stage}, best {_sheets(n)}")

    spent = 0.0
    best = None
    patterns = _Patterns(items, keep=compaction > 0)
    candidates = [(o, w) for o in _orders(items) for w in (1.0, 2.0, 4.0)]
    costs: list[float] = []  # evaluations of each skyline pass so far: the next one costs about their mean

    def skyline(order: Sequence[int], weight: float) -> tuple[int, float]:
        nonlocal spent, best
        sheets, ev = _pack(items, order, spec, u_axis, weight)
        spent += ev
        costs.append(ev)
        patterns.add(sheets)
        cost = _cost(sheets, items)
        if best is None or cost < best[0]:
            best = (cost, sheets, order, weight)
        report("skyline search", spent, len(best[1]))
        return cost

    skyline(*candidates[0])
    limit = budget + costs[0]  # the raster stages' allowance: the first pass is not charged to them
    found: list[list[list[Slot]]] = []  # layouts besides the skyline search's best
    kit = None
    prep = _RasterKit.cost(items)
    if len(items) > 1 and prep <= KIT_SHARE * budget and spent + prep <= limit:
        kit = _RasterKit.make(items, spec, u_axis)
        spent += prep
        kit = kit if kit.complete else None
    if kit is not None:
        before = spent
        raster, ev = _raster(items, spec, u_axis, int(limit - spent), None if progress is None else
                             lambda used, n: progress(min(1.0, (before + used) / budget),
                                                      f"{label}raster pass, {_sheets(n)} filled"),
                             kit=kit, bound=len(best[1]))
        spent += ev
        found += [raster] if raster is not None else []
        patterns.add(raster)
    for order, weight in candidates[1:]:
        if spent + np.mean(costs) > budget or spent + (1 + POCKET_COST * (kit is not None)) * np.mean(costs) > limit:
            break
        skyline(order, weight)

    def best_layout() -> list[list[Slot]]:
        return min([best[1], *found], key=lambda s: _cost(s, items))

    if kit is not None and spent + POCKET_COST * np.mean(costs) <= limit:
        try:
            filled, ev = _pack(items, best[2], spec, u_axis, best[3], kit=kit, cap=limit - spent)
            spent += ev
            found += [filled] if _spaced(items, filled, spec) else []
            patterns.add(filled)
        except OutOfBudget as stop:
            spent += stop.spent
        report("pocket filling", spent, len(best_layout()))
    if kit is not None and spent < limit:
        before = spent
        tail, ev = _repack_tail(items, best_layout(), spec, u_axis, kit, [best[2:]], limit - spent, patterns,
                                lambda used, n: report("repacking the emptiest sheets", before + used, n))
        spent += ev
        found.append(tail)
    usable = (spec.width - 2 * spec.margin) * (spec.height - 2 * spec.margin)
    lower = int(np.ceil(sum(it.area for it in items) / usable - 1e-9))
    rng = np.random.default_rng(20230)
    stall = 0
    while spent + np.mean(costs) <= budget and len(items) > 1 and len(best[1]) > lower and stall < STALL_LIMIT:
        cost0, sheets0, order0, weight = best
        order = list(order0)
        last = {i for i, _, _ in sheets0[-1]}
        movers = [k for k, i in enumerate(order) if i in last] or list(range(len(order)))
        a = int(movers[rng.integers(len(movers))])
        b = int(rng.integers(len(order)))
        item = order.pop(a)
        order.insert(min(b, a), item)
        stall = 0 if skyline(order, weight)[0] < cost0[0] else stall + 1
    if compaction > 0 and len(best_layout()) > 1:
        before = spent
        patterns.add(best_layout())
        joiner = _Joiner(items, spec, u_axis, (1.0 - RECOMBINE_SHARE) * compaction, kit, patterns)
        fewer = _eliminate(items, best_layout(), joiner,
                           lambda used, n: report("sparrow compaction", before + used, n))
        joiner.cap = compaction
        fewer = _recombine(items, fewer, patterns, joiner,
                           lambda used, n: report("recombining sheets", before + used, n))
        spent += joiner.spent
        found.append(fewer)
    return best_layout(), items, bad, int(spent)


def sheet_layouts(sheets: list[list[Slot]], items: list[_Item], colour: str, spec: SheetSpec,
                  first: int = 0) -> list[SheetLayout]:
    """Each part's own placement from its class's slots, sheet by sheet, numbered from ``first``."""
    out = []
    for n, slots in enumerate(sheets, start=first):
        pls = tuple(items[i].placement(items[items[i].cls], n, rotation % 360.0, off) for i, rotation, off in slots)
        out.append(SheetLayout(n, colour, spec.width, spec.height, pls, sum(items[i].area for i, _, _ in slots)))
    return out


def _checked(parts: Iterable[Part], spec: SheetSpec) -> list[Part]:
    spec.check()
    parts = list(parts)
    ids = [p.id for p in parts]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[0]
        raise NestingError(f"part id {dup!r} appears more than once")
    return parts


def colours_of(parts: Iterable[Part]) -> list[str]:
    """The parts' colours in sheet order: inner, outer, then any other by name."""
    return sorted({p.colour for p in parts}, key=lambda c: (c != "inner", c != "outer", c))


def colour_budget(parts: Sequence[Part], spec: SheetSpec, colour: str, max_evaluations: int | None = None) -> int:
    """One colour's share of the evaluation budget, in proportion to its part count."""
    budget = int(max_evaluations if max_evaluations is not None else spec.time_budget * EVALUATIONS_PER_SECOND)
    return max(1, int(budget * sum(p.colour == colour for p in parts) / max(1, len(parts))))


def compaction_budget(parts: Sequence[Part], spec: SheetSpec, colour: str, max_evaluations: int | None = None) -> int:
    """One colour's share of the compaction budget. The colours are nested side by side, so the
    shares even out their whole budgets (time share plus compaction): each colour is topped up to
    one level, and a colour whose time share alone passes it gets none. So no colour goes on
    compacting while another's core idles."""
    total = spec.compaction * EVALUATIONS_PER_SECOND
    if not total:
        return 0
    own = {c: colour_budget(parts, spec, c, max_evaluations) for c in colours_of(parts)}
    if colour not in own:
        return 0
    low = sorted(own.values())
    for k in range(1, len(low) + 1):
        level = (total + sum(low[:k])) / k
        if k == len(low) or level <= low[k]:
            break
    return int(max(0.0, level - own[colour]))


def nest_colour(parts: Iterable[Part], spec: SheetSpec, colour: str, progress: Progress | None = None,
                max_evaluations: int | None = None, label: str | None = None) -> NestResult:
    """The sheets of one colour of ``parts`` (numbered from 0) within that colour's budget share (and
    its share of ``spec.compaction``, see ``compaction_budget``); the colours of a set are
    independent, so they can be nested side by side and joined by ``merge``. Progress messages
    start with ``label`` (default: the colour and a colon)."""
    parts = _checked(parts, spec)
    budget = colour_budget(parts, spec, colour, max_evaluations)
    compaction = compaction_budget(parts, spec, colour, max_evaluations)
    group = [p for p in parts if p.colour == colour]
    sheets, items, bad, ev = _nest_colour(group, spec, budget, progress, f"{colour}: " if label is None else label,
                                          compaction)
    return NestResult(tuple(sheet_layouts(sheets, items, colour, spec)), tuple(bad), ev)


def merge(results: Iterable[NestResult]) -> NestResult:
    """Per-colour results joined in the given order, sheets renumbered consecutively."""
    sheets: list[SheetLayout] = []
    unplaced: list[Unplaced] = []
    spent = 0
    for r in results:
        for s in r.sheets:
            n = len(sheets)
            sheets.append(replace(s, index=n, placements=tuple(replace(q, sheet=n) for q in s.placements)))
        unplaced += r.unplaced
        spent += r.evaluations
    return NestResult(tuple(sheets), tuple(unplaced), spent)


def nest(parts: Iterable[Part], spec: SheetSpec = SheetSpec(), progress: Progress | None = None,
         max_evaluations: int | None = None) -> NestResult:
    """Nest parts by colour (inner sheets first) within a deterministic evaluation budget.

    The budget is ``max_evaluations`` or ``spec.time_budget * EVALUATIONS_PER_SECOND`` profile
    evaluations, so results never depend on machine speed; each colour gets a share in proportion
    to its part count (see ``nest_colour``). A pass starts only while the share still holds one of
    the average cost so far, so a colour does not overrun its share by a pass it cannot afford.
    """
    parts = _checked(parts, spec)
    colours = colours_of(parts)
    results = []
    for k, colour in enumerate(colours):
        def report(f: float, msg: str, _k=k) -> None:
            progress((_k + f) / len(colours), msg)

        results.append(nest_colour(parts, spec, colour, report if progress else None, max_evaluations))
    out = merge(results)
    if progress:
        progress(1.0, f"{len(out.sheets)} sheets")
    return out
