"""Closures and splices: cut rings open, split over-long strips, and lap the joints.

Physically a lap joint is the end of one piece extended by ``tab`` quads of the same strip,
lying over (outer strips) or under (inner strips) the start of the next piece -- always on
the side away from the other colour, one sheet thickness further out. The crossing rivets of
the lapped quads go through all three sheets (longer grip), and lap rivets on the strip's
centre line a quarter quad from each free edge keep the joint from hinging. A ring is one
piece whose last segment's tab laps its own start (the closure); a part that does not fit the
cutter's bay at any rotation is cut at quad boundaries into the fewest segments that fit,
spread evenly where that still fits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from occa_build.errors import UserError
from occa_build.fabrication.strips import Strip


class PartError(UserError):
    """A part cannot be made: it does not fit the bay even as one quad, or it overlaps itself."""


@dataclass(frozen=True)
class Segment:
    """Quads ``start .. stop-1`` of a strip, plus ``tab`` quads after ``stop`` (mod n for rings)."""

    strip: int
    index: int
    count: int
    start: int
    stop: int
    tab: int
    closure: bool

    @property
    def letter(self) -> str:
        return "" if self.count == 1 else _letters(self.index)

    def positions(self, n_quads: int) -> tuple[np.ndarray, np.ndarray]:
        """Strip positions of the cells (body then tab) and which are tab cells."""
        body = np.arange(self.start, self.stop)
        tab = (self.stop + np.arange(self.tab)) % n_quads
        return np.concatenate([body, tab]), np.concatenate([np.zeros(len(body), bool), np.ones(len(tab), bool)])


def _letters(i: int) -> str:
    """a, b, ..., z, aa, ab, ... for segment ``i``."""
    s = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        s = chr(97 + r) + s
    return s


Check = Callable[[np.ndarray, np.ndarray], "str | None"]


def _segments(strip_index: int, strip: Strip, stops: list[int], tab_quads: int) -> list[Segment]:
    """Segments ending at ``stops`` (last = n), with lap tabs where a joint follows."""
    n = strip.n_quads
    starts = [0] + stops[:-1]
    out = []
    for i, (a, b) in enumerate(zip(starts, stops)):
        if b < n:
            nxt = stops[i + 1] - b
            tab, closure = min(tab_quads, nxt), False
        elif strip.closed and n > 1:
            tab, closure = min(tab_quads, stops[0] if len(stops) > 1 else n - 1), True
        else:
            tab, closure = 0, False
        out.append(Segment(strip_index, i, len(stops), a, b, tab, closure))
    return out


def _ok(strip_index: int, strip: Strip, stops: list[int], tab_quads: int, check: Check) -> bool:
    return all(check(*s.positions(strip.n_quads)) is None for s in _segments(strip_index, strip, stops, tab_quads))


def plan_segments(strip_index: int, strip: Strip, tab_quads: int, check: Check, tag: str = "") -> list[Segment]:
    """Fewest segments of a strip that pass ``check(positions, is_tab)``, evenly spread if possible.

    ``check`` returns None when the developed piece is a simple polygon that fits the bay, else
    the reason. Raises PartError when even a single quad (with its tab) fails.
    """
    n = strip.n_quads
    if tab_quads < 1:
        raise PartError(f"closure/splice tabs need at least one quad, got {tab_quads}")
    if _ok(strip_index, strip, [n], tab_quads, check):
        return _segments(strip_index, strip, [n], tab_quads)

    stops: list[int] = []

    def piece(a: int, b: int) -> str | None:
        if b < n:
            tab = min(tab_quads, n - b)
        else:
            tab = min(tab_quads, stops[0] if stops else n - 1) if strip.closed and n > 1 else 0
        pos = np.concatenate([np.arange(a, b), (b + np.arange(tab)) % n])
        flags = np.concatenate([np.zeros(b - a, bool), np.ones(tab, bool)])
        return check(pos, flags)

    def piece_ok(a: int, b: int) -> bool:
        return piece(a, b) is None

    start = 0
    while start < n:
        lo, hi = start + 1, n
        why = piece(start, lo)
        if why:
            raise PartError(
                f"part {tag or strip_index} cannot be cut: quad {start + 1} with its lap tab alone {why} -- "
                "use a larger sheet (sheet.width/height, smaller sheet.margin) or a finer, smoother mesh"
            )
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if piece_ok(start, mid):
                lo = mid
            else:
                hi = mid - 1
        stops.append(lo)
        start = lo
    k = len(stops)
    even = [int(round(n * (i + 1) / k)) for i in range(k)]
    if len(set(even)) == k and _ok(strip_index, strip, even, tab_quads, check):
        stops = even
    elif not _ok(strip_index, strip, stops, tab_quads, check):
        stops = _repair(strip_index, strip, stops, tab_quads, check, tag)
    return _segments(strip_index, strip, stops, tab_quads)


def _repair(strip_index: int, strip: Strip, stops: list[int], tab_quads: int, check: Check, tag: str) -> list[int]:
    """Shorten greedy pieces one quad at a time until every piece (with its real tab) passes."""
    n = strip.n_quads
    for _ in range(n):
        segs = _segments(strip_index, strip, stops, tab_quads)
        bad = [s for s in segs if check(*s.positions(n)) is not None]
        if not bad:
            return stops
        s = bad[0]
        if s.stop - s.start <= 1:
            break
        i = s.index
        stops = stops[:i] + [s.stop - 1] + stops[i:]
        stops = sorted(set(stops))
    raise PartError(f"part {tag or strip_index} cannot be split into pieces that fit the sheet")


def lap_cells(strip: Strip, segments: list[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Faces and exit edges of every quad a tab laps over."""
    pos = np.concatenate([s.positions(strip.n_quads)[0][s.stop - s.start:] for s in segments] + [np.zeros(0, np.int64)])
    pos = pos.astype(np.int64)
    return strip.faces[pos], strip.exits[pos]
