"""Raster first-fit nesting: each part goes to the free spot of an occupancy grid that scores lowest
by one of a few placement rules (see SCORES); each sheet keeps the fullest of its rules' fills.

Collisions are found for every position at once by FFT correlation of a part's mask with the
sheet's occupancy. Both rasters are conservative (every cell a shape touches is marked), so a
position with no shared cell keeps the true spacing; the caller still checks the exact geometry.
Unlike the skyline, a part can drop into any pocket, including the inside of a bent strip.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.fft as sf

from occa_build.fabrication.nest_geometry import transform
from occa_build.opencv import cv2

QUAD_SEGS = 8
SUB = 4  # sub-cells per cell side when painting
COARSE = 4  # fine cells per coarse cell side in the quick rejection pass
FFT_WORKERS = 1  # scipy.fft threads: the executor already runs tasks side by side
_SAG = 1.0 / np.cos(np.pi / (4 * QUAD_SEGS))  # shapely's buffer is inscribed; this circumscribes it
_SUBPIXEL = 4  # cv2.fillPoly fixed-point bits
_BLOCK = np.ones((SUB, SUB), np.uint8)


@dataclass(frozen=True)
class RasterGrid:
    """The usable sheet area as cells of size ``cell`` (mm), padded by ``pad`` on every side."""

    usable: tuple[float, float]
    origin: tuple[float, float]
    cell: float
    pad: float
    shape: tuple[int, int]
    u_axis: int

    @classmethod
    def make(cls, width: float, height: float, margin: float, gap: float, cell: float, u_axis: int) -> "RasterGrid":
        pad = gap + 2 * cell
        usable = (width - 2 * margin, height - 2 * margin)
        ny = sf.next_fast_len(int(np.ceil((usable[1] + 2 * pad) / cell)) + 1, real=True)
        nx = sf.next_fast_len(int(np.ceil((usable[0] + 2 * pad) / cell)) + 1, real=True)
        return cls(usable, (margin - pad, margin - pad), cell, pad, (ny, nx), u_axis)

    @property
    def touch(self) -> float:
        """Dilation after which a shape's raster marks every cell the shape touches: each cell is
        marked when any of its SUB x SUB sub-cell centres falls inside, so a sub-cell's half-diagonal
        plus the fixed-point rounding of the vertices suffices."""
        return self.cell * (np.sqrt(0.5) / SUB + 2.0 ** -_SUBPIXEL / SUB)

    def paint(self, ring: np.ndarray, out: np.ndarray, origin: np.ndarray) -> None:
        """Mark the cells of ``out`` (cells from ``origin``) with a sub-cell centre inside a closed ring."""
        sub = (ring - origin) / self.cell * SUB
        lo = np.maximum(np.floor(sub.min(axis=0)).astype(int) // SUB, 0)
        hi = np.minimum(-(-np.ceil(sub.max(axis=0)).astype(int) // SUB) + 1, out.shape[::-1])
        if np.any(hi <= lo):
            return
        fine = np.zeros(((hi[1] - lo[1]) * SUB, (hi[0] - lo[0]) * SUB), np.uint8)
        pts = np.round((sub - lo * SUB - 0.5) * (1 << _SUBPIXEL)).astype(np.int32)
        cv2.fillPoly(fine, [pts], 255, lineType=cv2.LINE_8, shift=_SUBPIXEL)
        block = cv2.dilate(fine, _BLOCK, anchor=(0, 0))[::SUB, ::SUB] > 0  # any marked sub-cell in each cell
        out[lo[1]:hi[1], lo[0]:hi[0]] |= block.astype(np.uint8)


def depth(cells: np.ndarray) -> float:
    """Largest chamfer distance (5 x 5 mask, in cells) from a marked cell to an unmarked one or the
    edge. A mask fits inside a free region only if its depth is no greater than the region's: any
    distance to a set shrinks as the set grows, and the chamfer one is four times quicker than
    the exact Euclidean one."""
    padded = np.pad(cells.astype(np.uint8), 1)
    return float(cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_5).max())


def _ring(outline: np.ndarray, distance: float) -> np.ndarray:
    from shapely import Polygon, get_coordinates

    return get_coordinates(Polygon(outline).buffer(distance * _SAG, quad_segs=QUAD_SEGS).exterior)[:-1]


def _pool_occupied(occupied: np.ndarray, f: int, shape: tuple[int, int]) -> np.ndarray:
    """Coarse occupancy: a coarse cell is occupied only if all its fine cells are (an optimistic view)."""
    out = np.zeros((shape[0] * f, shape[1] * f), np.uint8)
    out[:occupied.shape[0], :occupied.shape[1]] = occupied
    return out.reshape(shape[0], f, shape[1], f).min(axis=(1, 3))


def _pool_mask(mask: np.ndarray, f: int) -> np.ndarray:
    """Coarse mask: the coarse cells that the fine mask covers wholly at every sub-cell shift, i.e.
    the fine mask eroded by a (2f - 1) square, sampled every f cells."""
    mh, mw = mask.shape
    ch, cw = -(-(mh + f) // f), -(-(mw + f) // f)
    padded = np.zeros((ch * f, cw * f), np.uint8)
    padded[:mh, :mw] = mask
    eroded = cv2.erode(padded, np.ones((2 * f - 1, 2 * f - 1), np.uint8), borderType=cv2.BORDER_CONSTANT,
                       borderValue=0)
    return eroded[::f, ::f]


@dataclass(frozen=True)
class RasterShape:
    """One part's allowed rotations as cropped masks (fine and coarse), with the rotated outline's low
    corner and extent, and the masks' cell counts and depths for quick rejection."""

    rotations: tuple[float, ...]
    lows: np.ndarray
    exts: np.ndarray
    cells: np.ndarray
    depths: np.ndarray
    masks: tuple[np.ndarray, ...]
    coarse: tuple[np.ndarray, ...]

    @classmethod
    def make(cls, outline: np.ndarray, rotations: Sequence[float], grid: RasterGrid, gap: float) -> "RasterShape":
        keep, lows, exts, masks = [], [], [], []
        for a in rotations:
            q = transform(outline, a, (0.0, 0.0))
            lo = q.min(axis=0)
            ext = q.max(axis=0) - lo
            if ext[0] > grid.usable[0] + 1e-9 or ext[1] > grid.usable[1] + 1e-9:
                continue
            span = np.ceil((ext + 2 * grid.pad) / grid.cell).astype(int) + 1
            m = np.zeros((span[1], span[0]), np.uint8)
            grid.paint(_ring(q - lo, gap + grid.touch), m, np.array([-grid.pad, -grid.pad]))
            keep.append(float(a))
            lows.append(lo)
            exts.append(ext)
            masks.append(m)
        return cls(tuple(keep), np.asarray(lows).reshape(-1, 2), np.asarray(exts).reshape(-1, 2),
                   np.array([int(m.sum()) for m in masks], int), np.array([depth(m) for m in masks]),
                   tuple(masks), tuple(_pool_mask(m, COARSE) for m in masks))


SCORES = ("sum", "across", "along", "corner")  # in the order they pay off on Occa's white strips


def _score(rule: str, pos: np.ndarray, ext: np.ndarray, grid: RasterGrid) -> tuple[np.ndarray, np.ndarray]:
    """Primary and tie-break scores of positions (low corners, mm from the usable corner), lower first:
    'across' fills the sheet's short side first, 'along' its long side, 'sum' leans to the short
    side, 'corner' grows the filled rectangle evenly."""
    u, v = grid.u_axis, 1 - grid.u_axis
    far = pos + ext
    if rule == "across":
        return far[:, v], pos[:, u]
    if rule == "along":
        return far[:, u], pos[:, v]
    if rule == "sum":
        return far[:, v] + 0.5 * far[:, u], pos[:, u]
    if rule == "corner":
        return np.maximum(far[:, v] / grid.usable[v], far[:, u] / grid.usable[u]), pos[:, v]
    raise ValueError(f"unknown raster score {rule!r}")


WORK = ("searches", "coarse masks", "fine masks", "free positions", "spectra")
"""What a placement search's time is made of, as ``RasterSheet.work`` counts it: the search itself,
each rotation mask correlated over the coarse grid and each over the fine one (most of a search's
time wherever the coarse test passes), the free positions scored, and the sheet's occupancy
spectra (after each placement)."""


class RasterSheet:
    """One sheet's occupancy and the parts committed to it."""

    def __init__(self, grid: RasterGrid) -> None:
        self.grid = grid
        self.occupied = np.zeros(grid.shape, np.uint8)
        self.coarse_shape = tuple(sf.next_fast_len(n // COARSE + 3, real=True) for n in grid.shape)
        self.items: list[tuple[int, float, np.ndarray]] = []
        self.work = np.zeros(len(WORK))  # what the placement searches did so far, counted as WORK says
        self._spectra: tuple[np.ndarray, np.ndarray] | None = None
        self._room: tuple[int, float] | None = None

    def room(self) -> tuple[int, float]:
        """Cell count of the largest connected free region and the free space's depth: no mask with
        more cells or more depth can fit."""
        if self._room is None:
            free = 1 - self.occupied
            n, _, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
            self._room = (int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0, depth(free))
        return self._room

    def fitting(self, shape: RasterShape) -> np.ndarray:
        """Indices of the shape's rotations that pass the cheap size tests."""
        cells, deep = self.room()
        return np.nonzero((shape.cells <= cells) & (shape.depths <= deep + 1e-6))[0]

    def _free(self, masks: Sequence[np.ndarray], spectrum: np.ndarray, size: tuple[int, int],
              limits: Sequence[np.ndarray]) -> list[np.ndarray]:
        """For each mask, which offsets (rows, columns up to its limit) share no cell with the occupancy."""
        stack = np.zeros((len(masks), *size), np.float32)
        for n, m in enumerate(masks):
            stack[n, :m.shape[0], :m.shape[1]] = m
        hits = sf.irfft2(spectrum[None] * np.conj(sf.rfft2(stack, axes=(1, 2), workers=FFT_WORKERS)), s=size,
                         axes=(1, 2), workers=FFT_WORKERS)
        return [hits[n, :hi[1] + 1, :hi[0] + 1] < 0.5 for n, hi in enumerate(limits)]

    def best(self, shape: RasterShape, rule: str = SCORES[0]) -> tuple[tuple[float, float], int, np.ndarray] | None:
        """Lowest score by ``rule`` (see SCORES) over the shape's rotations: (score, rotation index,
        translation of the rotated part), or None if nothing fits. Rotations are first tested on the
        optimistic coarse grid, which can only rule positions out."""
        grid = self.grid
        sel = self.fitting(shape)
        if not len(sel):
            return None
        self.work[0] += 1
        self.work[1] += len(sel)
        if self._spectra is None:
            self.work[4] += 1
            occ = self.occupied.astype(np.float32)
            coarse = _pool_occupied(self.occupied, COARSE, self.coarse_shape).astype(np.float32)
            self._spectra = (sf.rfft2(occ, workers=FFT_WORKERS), sf.rfft2(coarse, workers=FFT_WORKERS))
        limits = {int(k): np.floor((np.asarray(grid.usable) - shape.exts[k]) / grid.cell + 1e-9).astype(int)
                  for k in sel}
        rough = self._free([shape.coarse[k] for k in sel], self._spectra[1], self.coarse_shape,
                           [limits[int(k)] // COARSE for k in sel])
        sel = [int(k) for k, ok in zip(sel, rough) if ok.any()]
        if not sel:
            return None
        self.work[2] += len(sel)
        fine = self._free([shape.masks[k] for k in sel], self._spectra[0], grid.shape, [limits[k] for k in sel])
        best = None
        for k, free in zip(sel, fine):
            jj, ii = np.nonzero(free)
            self.work[3] += len(jj)
            if not len(jj):
                continue
            pos = np.stack([ii, jj], axis=1) * grid.cell
            first, second = _score(rule, pos, shape.exts[k], grid)
            i = int(np.lexsort((second, first))[0])
            score = (round(float(first[i]), 6), round(float(second[i]), 6))
            if best is None or score < best[0]:
                at = np.asarray(grid.origin) + grid.pad + pos[i] - shape.lows[k]
                best = (score, k, at)
        return best

    def place(self, index: int, rotation: float, outline: np.ndarray, offset: np.ndarray) -> None:
        """Commit a part (its outline in sheet coordinates) to the occupancy."""
        self.grid.paint(_ring(outline, self.grid.touch), self.occupied, np.asarray(self.grid.origin))
        self._spectra = None
        self._room = None
        self.items.append((index, rotation, offset))


class OutOfBudget(Exception):
    """A bounded search stopped before it would have run past its cap; ``spent`` is what it used."""

    def __init__(self, spent: float) -> None:
        super().__init__(spent)
        self.spent = spent


def fill(sheet: RasterSheet, remaining: Sequence[int], shapes: dict[int, RasterShape], classes: Sequence[int],
         outline_at: Callable[[int, float, np.ndarray], np.ndarray], rule: str = SCORES[0],
         cost: Sequence[float] = (0, 1, 0, 0, 0), cap: float | None = None) -> tuple[list[int], float]:
    """Fill ``sheet``, which may hold parts already, first-fit in ``remaining`` order by one score rule:
    returns the parts left and the work done, priced by ``cost`` (per unit of each of WORK; by
    default the coarse masks tried). Raises OutOfBudget with the work done once that passes ``cap``."""
    left = list(remaining)
    dead: set[int] = set()
    price = np.asarray(cost, float)
    start = sheet.work.copy()
    while True:
        found = None
        for pos, i in enumerate(left):
            c = classes[i]
            if c in dead:
                continue
            spot = sheet.best(shapes[c], rule)
            spent = float((sheet.work - start) @ price)
            if cap is not None and spent > cap:
                raise OutOfBudget(spent)
            if spot is None:
                dead.add(c)
                continue
            found = (pos, i, spot)
            break
        if found is None:
            return left, float((sheet.work - start) @ price)
        pos, i, (_, k, at) = found
        rotation = shapes[classes[i]].rotations[k]
        sheet.place(i, rotation, outline_at(i, rotation, at), at)
        del left[pos]


def first_fit(order: Sequence[int], shapes: dict[int, RasterShape], classes: Sequence[int], areas: Sequence[float],
              outline_at: Callable[[int, float, np.ndarray], np.ndarray], grid: RasterGrid,
              rules: Sequence[str] = SCORES[:1], cost: Sequence[float] = (0, 1, 0, 0, 0), cap: float | None = None,
              progress: Callable[[int, float], None] | None = None,
              give_up: Callable[[list[RasterSheet], list[int]], bool] | None = None,
              afford: Callable[[np.ndarray], int] | None = None,
              ) -> tuple[list[RasterSheet] | None, float]:
    """Fill sheets one by one. Each sheet is filled once per score rule, each step placing the first
    part in ``order`` that fits anywhere; the fill with the most part area (``areas[i]``) is kept.

    Part i uses its class's shape ``shapes[classes[i]]``; ``outline_at(i, rotation, offset)`` is the
    outline that a class placement gives part i, in sheet coordinates. Returns the sheets (None when
    the run stopped once its work, priced by ``cost`` as in ``fill``, passed ``cap``, so a bounded
    run stays deterministic) and the work done. ``progress(sheets, work)`` is called after each
    sheet; the run also stops with None once ``give_up(sheets, remaining)`` says it is not worth
    going on. With ``afford``, only the first ``afford(work)`` rules are used, ``work`` being what
    the first sheet's fill by the first rule did (``RasterSheet.work``: a pass's cost is known only
    once it has started); with none, the run stops there with None.
    """
    sheets: list[RasterSheet] = []
    spent = 0.0
    remaining = list(order)
    rules = list(rules)
    while remaining:
        best = None
        k = 0
        while k < len(rules):
            sheet = RasterSheet(grid)
            try:
                left, used = fill(sheet, remaining, shapes, classes, outline_at, rules[k], cost,
                                  None if cap is None else cap - spent)
            except OutOfBudget as stop:
                return None, spent + stop.spent
            spent += used
            if afford is not None and not sheets and k == 0:
                rules = rules[:afford(sheet.work)]
                if not rules:
                    return None, spent
            area = sum(areas[i] for i, _, _ in sheet.items)
            if best is None or area > best[0] + 1e-6:
                best = (area, sheet, left)
            k += 1
        _, sheet, remaining = best
        if not sheet.items:
            raise AssertionError(f"part {remaining[0]} fits no empty sheet")
        sheets.append(sheet)
        if progress:
            progress(len(sheets), spent)
        if give_up is not None and remaining and give_up(sheets, remaining):
            return None, spent
    return sheets, spent
