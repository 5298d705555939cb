"""Skyline sheets: parts stacked along v over fine columns in u, true shape column by column."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from occa_build.fabrication.nest_geometry import Profile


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
        for prof in profiles:
            nb = len(prof.low)
            nk = self.columns - nb + 1
            if nk <= 0 or self.sky.min() + prof.v_extent > self.v_limit + 1e-9:
                continue
            win = sliding_window_view(self.sky, nb)
            voff = np.maximum((win - prof.low).max(axis=1), self.v_floor + self.gap_pad - prof.v_low)
            top = voff + prof.v_high
            ok = top <= self.v_limit + 1e-9
            lo_k = int(np.ceil((self.u_min - self.u_origin - prof.u_raw_lo) / self.dx - 1e-9))
            hi_k = int(np.floor((self.u_max - self.u_origin - prof.u_raw_hi) / self.dx + 1e-9))
            ks = np.arange(nk)
            ok &= (ks >= lo_k) & (ks <= hi_k)
            if not ok.any():
                continue
            mean_sky = (csum[nb:] - csum[:-nb]) / nb
            gap = voff + prof.low.mean() - mean_sky
            score = mean_sky + self.gap_weight * gap
            score = np.where(ok, score, np.inf)
            k = int(np.argmin(score))
            if best is None or score[k] < best.score - 1e-9:
                best = Spot(float(score[k]), prof, k, float(voff[k]))
        return best

    def place(self, index: int, spot: Spot) -> np.ndarray:
        """Commit a spot; returns the translation (x, y) to apply after rotating the part."""
        prof, k = spot.profile, spot.column
        nb = len(prof.low)
        seg = self.sky[k:k + nb]
        np.maximum(seg, spot.v_offset + prof.high, out=seg)
        offset = np.zeros(2)
        offset[self.u_axis] = self.u_origin + k * self.dx - prof.u0
        offset[1 - self.u_axis] = spot.v_offset
        self.items.append((index, prof, offset))
        return offset
