"""Geometry for nesting: rigid transforms, candidate rotations and conservative column profiles."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

BLOCK = 64  # profile columns per block in the skyline's lower bound of a part's offset


def rotation_matrix(degrees: float) -> np.ndarray:
    """2x2 counter-clockwise rotation."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def transform(points: np.ndarray, degrees: float, offset: tuple[float, float] | np.ndarray) -> np.ndarray:
    """Rotate points about the origin then translate (never mirrors)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    return pts @ rotation_matrix(degrees).T + np.asarray(offset, float)


def long_axis_angle(outline: np.ndarray) -> float:
    """Direction (degrees, in [0, 180)) of the long side of the minimum-area bounding rectangle."""
    from shapely import MultiPoint, minimum_rotated_rectangle

    rect = np.asarray(minimum_rotated_rectangle(MultiPoint(outline)).exterior.coords)[:4]
    sides = np.diff(np.vstack([rect, rect[:1]]), axis=0)[:2]
    lengths = np.hypot(sides[:, 0], sides[:, 1])
    a, b = sides[np.argmax(lengths)]
    return float(np.degrees(np.arctan2(b, a)) % 180.0)


def densify(ring: np.ndarray, step: float) -> np.ndarray:
    """Closed ring resampled so that no segment is longer than step (original vertices kept)."""
    nxt = np.roll(ring, -1, axis=0)
    seg = np.hypot(*(nxt - ring).T)
    k = np.maximum(1, np.ceil(seg / step).astype(int))
    i = np.repeat(np.arange(len(ring)), k)
    first = np.repeat(np.cumsum(k) - k, k)
    t = (np.arange(int(k.sum())) - first) / k[i]
    return ring[i] + t[:, None] * (nxt[i] - ring[i])


@dataclass(frozen=True)
class Profile:
    """A part at one rotation, seen column by column along the packing axis u.

    Column j covers u in [u0 + j*dx, u0 + (j+1)*dx) where u0 is the dilated shape's minimum u.
    ``low[j]`` bounds the dilated shape from below in v, ``high[j]`` bounds the raw shape from above
    (-inf where the raw shape is absent); both relative to the rotated part's own frame.
    """

    rotation: float
    u0: float
    low: np.ndarray
    high: np.ndarray
    v_low: float
    v_high: float
    u_extent: float
    v_extent: float
    u_raw_lo: float
    u_raw_hi: float
    tier: int = 0

    @cached_property
    def low_max(self) -> float:
        return float(self.low.max())

    @cached_property
    def low_mean(self) -> float:
        return float(self.low.mean())

    @cached_property
    def blocks(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Blocks of ``BLOCK`` columns covering ``low`` (the last one flush with its end, so it may
        overlap; one block of all columns when there are fewer): the width, each block's first
        column and the maximum of ``low`` over it."""
        n = len(self.low)
        width = min(BLOCK, n)
        starts = np.arange(0, n - width + 1, width)
        if starts[-1] != n - width:
            starts = np.append(starts, n - width)
        return width, starts, np.lib.stride_tricks.sliding_window_view(self.low, width)[starts].max(axis=1)


def column_bounds(ring: np.ndarray, u_axis: int, origin: float, dx: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-column conservative min/max of v for a closed ring (segments credited to every column they touch)."""
    pts = densify(ring, 0.5 * dx)
    nxt = np.roll(pts, -1, axis=0)
    u, v = pts[:, u_axis], pts[:, 1 - u_axis]
    un, vn = nxt[:, u_axis], nxt[:, 1 - u_axis]
    ca = np.clip(np.floor((np.minimum(u, un) - origin) / dx).astype(int), 0, n - 1)
    cb = np.clip(np.floor((np.maximum(u, un) - origin) / dx).astype(int), 0, n - 1)
    lo_v, hi_v = np.minimum(v, vn), np.maximum(v, vn)
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    for c in (ca, cb):
        np.minimum.at(lo, c, lo_v)
        np.maximum.at(hi, c, hi_v)
    return lo, hi


def make_profile(outline: np.ndarray, dilated: np.ndarray, rotation: float, u_axis: int, dx: float,
                 tier: int = 0) -> Profile:
    """Column profile of a part (raw outline and its spacing dilation) at a rotation."""
    raw = transform(outline, rotation, (0.0, 0.0))
    big = transform(dilated, rotation, (0.0, 0.0))
    u0 = float(big[:, u_axis].min())
    n = int(np.ceil((float(big[:, u_axis].max()) - u0) / dx - 1e-9)) or 1
    low, _ = column_bounds(big, u_axis, u0, dx, n)
    _, high = column_bounds(raw, u_axis, u0, dx, n)
    low = np.where(np.isfinite(low), low, np.nanmin(low[np.isfinite(low)]))
    rv = raw[:, 1 - u_axis]
    ru = raw[:, u_axis]
    return Profile(rotation, u0, low, high, float(rv.min()), float(rv.max()),
                   float(ru.max() - ru.min()), float(rv.max() - rv.min()), float(ru.min() - u0),
                   float(ru.max() - u0), tier)


def candidate_rotations(outline: np.ndarray, mode: str, step: float, u_axis: int,
                        usable: tuple[float, float], fine: bool = True) -> list[tuple[float, int]]:
    """Rotations worth trying, as (degrees, tier): tier 0 lays the long axis along u (both ways, with
    small tilts), tier 1 lays it across; only rotations that fit the usable area are returned."""
    base = long_axis_angle(outline)
    target = 90.0 if u_axis == 1 else 0.0
    natural = (target - base) % 360.0
    if mode == "locked":
        allowed = np.array([0.0, 180.0])
    elif mode == "steps":
        allowed = np.arange(0.0, 360.0 - 1e-9, step)
    else:
        allowed = None
    wishes = [(natural, 0), (natural + 180.0, 0), (natural + 90.0, 1), (natural + 270.0, 1)]
    picks: list[tuple[float, int]] = []
    for w, tier in wishes:
        if allowed is None:
            tilts = [0.0, -2.0, 2.0] if fine and tier == 0 else [0.0]
            picks += [((w + t) % 360.0, tier) for t in tilts]
        else:
            d = np.abs((allowed - w + 180.0) % 360.0 - 180.0)
            order = np.argsort(d, kind="stable")
            near = [i for i in order[:2] if d[i] < 0.75 * step + 1e-9] if fine and tier == 0 else order[:1]
            picks += [(float(allowed[i]), tier if d[i] <= 45.0 else 1) for i in near]
    seen: dict[float, int] = {}
    for a, tier in picks:
        a = round(a % 360.0, 6)
        seen[a] = min(tier, seen.get(a, tier))
    fits = [(a, t) for a, t in seen.items() if _fits(outline, a, usable, u_axis)]
    if fits:
        return fits
    sweep = np.arange(0.0, 360.0, 0.5) if allowed is None else allowed
    return [(float(a), 1) for a in sweep if _fits(outline, a, usable, u_axis)][:4]


RASTER_TURNS = 16  # rotations per part in the raster pass when rotation is free


def raster_rotations(outline: np.ndarray, mode: str, step: float, u_axis: int) -> list[float]:
    """Rotations for the raster pass: 16 even turns from the long-axis-along-u pose when free, the
    allowed angles nearest to those turns on a step grid, 0 and 180 when locked."""
    natural = ((90.0 if u_axis == 1 else 0.0) - long_axis_angle(outline)) % 360.0
    turns = (natural + np.arange(RASTER_TURNS) * 360.0 / RASTER_TURNS) % 360.0
    if mode == "locked":
        return [0.0, 180.0]
    if mode == "steps":
        turns = (np.round(turns / step) * step) % 360.0
    return sorted({round(float(a), 6) % 360.0 for a in turns})


def _fits(outline: np.ndarray, degrees: float, usable: tuple[float, float], u_axis: int) -> bool:
    """Whether the rotated outline's box fits the usable u/v lengths."""
    p = transform(outline, degrees, (0.0, 0.0))
    ext = p.max(axis=0) - p.min(axis=0)
    return bool(ext[u_axis] <= usable[0] + 1e-9 and ext[1 - u_axis] <= usable[1] + 1e-9)


def canonical_pose(outline: np.ndarray, tol: float = 0.004) -> tuple[bytes, float, np.ndarray] | None:
    """A key shared by congruent outlines (rotation and translation, never mirroring) and the pose
    that maps the canonical shape onto this one: angle (degrees) and vertex centroid.

    The canonical shape lies along its principal axis, centred, with vertices rounded to ``tol``
    and the cycle starting at the smallest vertex; of the two axis directions the smaller key
    wins. Near-isotropic outlines (no stable axis) get None.
    """
    pts = np.asarray(outline, float)
    centre = pts.mean(axis=0)
    x = pts - centre
    w, v = np.linalg.eigh(x.T @ x)
    if w[1] - w[0] <= 1e-6 * max(w[1], 1e-300):
        return None
    axis = float(np.arctan2(v[1, 1], v[0, 1]))
    best: tuple[bytes, float] | None = None
    for a in (axis, axis + np.pi):
        c, s = np.cos(a), np.sin(a)
        q = np.round(x @ np.array([[c, -s], [s, c]]) / tol).astype(np.int64)
        q = np.roll(q, -int(np.lexsort((q[:, 1], q[:, 0]))[0]), axis=0)
        key = q.tobytes()
        if best is None or key < best[0]:
            best = (key, a)
    return best[0], float(np.degrees(best[1])), centre
