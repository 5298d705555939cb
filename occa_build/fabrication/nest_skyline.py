"""Skyline sheets: parts stacked along v over fine columns in u, true shape column by column."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import as_strided

from occa_build.fabrication.nest_geometry import Profile


BATCH = 32  # columns whose exact offset is computed at a time
WORK = ("rotations", "searches", "batches", "bound cells", "exact cells")
"""What the placement searches' time is made of, as ``SkylineSheet.work`` counts it: the rotations
tried, the column searches made (those the window test did not rule out), the batches of exact
offsets, and the cells (skyline against profile values) of the block bounds and of the exact
offsets computed."""


@dataclass
class Spot:
    """A candidate position: profile, first column, v offset and its score (lower is better)."""

    score: float
    profile: Profile
    column: int
    v_offset: float


@dataclass
class SkylineSheet:
    """One sheet: skyline of the highest raw v per u column, plus what sits on it."""

    columns: int
    dx: float
    u_origin: float
    v_floor: float
    v_limit: float
    u_axis: int
    u_min: float = -np.inf
    u_max: float = np.inf
    gap_pad: float = 0.0
    gap_weight: float = 2.0
    sky: np.ndarray = field(init=False)
    items: list[tuple[int, Profile, np.ndarray]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sky = np.full(self.columns, self.v_floor)
        self.work = np.zeros(len(WORK))
        self._levels: list[np.ndarray] | None = None
        self._views: dict[int, np.ndarray] = {}

    def _window_max(self, nb: int) -> np.ndarray:
        """Max of the skyline over every window of ``nb`` columns, O(columns) from a sparse table."""
        if self._levels is None:
            levels = [self.sky]
            while 2 ** len(levels) <= self.columns:
                prev, half = levels[-1], 2 ** (len(levels) - 1)
                levels.append(np.maximum(prev[:-half], prev[half:]))
            self._levels = levels
        k = nb.bit_length() - 1
        table = self._levels[k]
        return np.maximum(table[: self.columns - nb + 1], table[nb - 2 ** k: nb - 2 ** k + self.columns - nb + 1])

    def best(self, profiles: list[Profile]) -> Spot | None:
        """Lowest-scoring feasible position, trying tier-1 rotations only when tier 0 has none."""
        csum = np.concatenate([[0.0], np.cumsum(self.sky)])
        for tier in sorted({p.tier for p in profiles}):
            spot = self._best(csum, [p for p in profiles if p.tier == tier])
            if spot is not None:
                return spot
        return None

    def _best(self, csum: np.ndarray, profiles: list[Profile]) -> Spot | None:
        """Lowest-scoring feasible position over the given rotations, or None."""
        best: Spot | None = None
        self.work[0] += len(profiles)
        for prof in profiles:
            nb = len(prof.low)
            nk = self.columns - nb + 1
            if nk <= 0 or self.sky.min() + prof.v_extent > self.v_limit + 1e-9:
                continue
            # voff >= max(sky over the window) - max(low): when that cannot fit anywhere, neither can the part
            if (self._window_max(nb) - prof.low_max).min() + prof.v_high > self.v_limit + 1e-9:
                continue
            spot = self._best_spot(csum, prof, nb, nk)
            if spot is not None and (best is None or spot.score < best.score - 1e-9):
                best = spot
        return best

    def _windows(self, nb: int) -> np.ndarray:
        """Every window of ``nb`` skyline columns, one per row: a view of ``sky``, so it stays
        current as parts are placed."""
        win = self._views.get(nb)
        if win is None:
            s = self.sky.strides[0]
            win = self._views[nb] = as_strided(self.sky, (self.columns - nb + 1, nb), (s, s), writeable=False)
        return win

    def _lower(self, prof: Profile, lo_k: int, hi_k: int, floor: float) -> np.ndarray:
        """A lower bound of the v offset at columns ``lo_k..hi_k``: over each block of profile
        columns (``Profile.blocks``), the skyline's maximum less the profile's (a part's offset is at least
        ``sky[k + j] - low[j]`` for every column j)."""
        width, starts, tops_low = prof.blocks
        tops = self._window_max(width)
        n, s = hi_k + 1 - lo_k, tops.strides[0]
        regular = len(starts) - int(len(starts) > 1 and int(starts[-1]) % width != 0)
        view = np.ndarray((regular, n), tops.dtype, tops, lo_k * s, (width * s, s))
        lower = np.maximum((view - tops_low[:regular, None]).max(axis=0), floor)
        for start, top in zip(starts[regular:].tolist(), tops_low[regular:].tolist()):
            np.maximum(lower, tops[lo_k + start:hi_k + 1 + start] - top, out=lower)
        return lower

    def _best_spot(self, csum: np.ndarray, prof: Profile, nb: int, nk: int) -> Spot | None:
        """Best position of one profile: the argmin over every column of the score, found by
        bounding each column's offset block by block (``_lower``), then computing exact offsets
        in order of the bound only for the columns whose bound could still win (same result as
        computing all)."""
        floor = self.v_floor + self.gap_pad - prof.v_low
        lo_k = max(0, int(np.ceil((self.u_min - self.u_origin - prof.u_raw_lo) / self.dx - 1e-9)))
        hi_k = min(nk - 1, int(np.floor((self.u_max - self.u_origin - prof.u_raw_hi) / self.dx + 1e-9)))
        if lo_k > hi_k:
            return None
        self.work[1] += 1
        self.work[3] += len(prof.blocks[1]) * (hi_k + 1 - lo_k)
        lower = self._lower(prof, lo_k, hi_k, floor)
        ok = lower + prof.v_high <= self.v_limit + 1e-9
        if not ok.any():
            return None
        ks, lower = np.flatnonzero(ok) + lo_k, lower[ok]
        mean_sky = (csum[ks + nb] - csum[ks]) / nb
        lmean = prof.low_mean
        w = self.gap_weight
        bound = mean_sky + w * (lower + lmean - mean_sky)
        rank = np.argsort(bound, kind="stable")
        bound, order, mean_sky = bound[rank], ks[rank], mean_sky[rank]
        win = self._windows(nb)
        best_score, best_k, best_v = np.inf, -1, 0.0
        for start in range(0, len(order), BATCH):
            chunk = order[start:start + BATCH]
            if bound[start] > best_score:
                break
            rows = win[chunk]
            self.work[2] += 1
            self.work[4] += rows.size
            rows -= prof.low
            voff = np.maximum(rows.max(axis=1), floor)
            mean = mean_sky[start:start + BATCH]
            score = mean + w * (voff + lmean - mean)
            score[voff + prof.v_high > self.v_limit + 1e-9] = np.inf
            m = float(score.min())
            if m <= best_score:
                at = score == m
                k = int(chunk[at].min())
                if m < best_score or k < best_k:
                    best_score, best_k, best_v = m, k, float(voff[at][np.argmin(chunk[at])])
        if best_k < 0:
            return None
        return Spot(float(best_score), prof, best_k, float(best_v))

    def place(self, index: int, spot: Spot) -> np.ndarray:
        """Commit a spot; returns the translation (x, y) to apply after rotating the part."""
        prof, k = spot.profile, spot.column
        nb = len(prof.low)
        seg = self.sky[k:k + nb]
        np.maximum(seg, spot.v_offset + prof.high, out=seg)
        self._levels = None
        offset = np.zeros(2)
        offset[self.u_axis] = self.u_origin + k * self.dx - prof.u0
        offset[1 - self.u_axis] = spot.v_offset
        self.items.append((index, prof, offset))
        return offset
