"""Closures and splices: cut rings open, split over-long strips, and lap the joints.

Physically a lap joint is the end of one piece extended by ``tab`` quads of the same strip,
lying over (outer strips) or under (inner strips) the start of the next piece -- always on
the side away from the other colour, one sheet thickness further out. The crossing rivets of
the lapped quads go through all three sheets (longer grip), and lap rivets on the strip's
centre line a quarter quad from each free edge keep the joint from hinging. A ring is one
piece whose last segment's tab laps its own start (the closure); a part that does not fit the
cutter's bay at any rotation is cut at quad boundaries into the fewest segments that fit,
with the cuts (and a split ring's seam) where the pieces' minimum rectangles have the least
total area: a Y-shaped piece around a junction fills its rectangle worst, so the cuts go
through the junction, and the sheets hold more parts. Given a price for a piece (the
rectangle area a splice is worth), such a part is cut where pieces plus rectangle area cost
least instead, which may be into more pieces: more splices, fewer sheets.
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
        """Strip positions of the cells (body then tab) and which are tab cells.

        A ring cut at a seam other than quad 0 has segments with ``stop`` up to ``start + n``
        (positions taken mod n).
        """
        body = np.arange(self.start, self.stop) % n_quads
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


Measure = Callable[[np.ndarray, np.ndarray], "tuple[str | None, float]"]
Sizes = Callable[[np.ndarray], "tuple[np.ndarray, np.ndarray]"]


def _segments(strip_index: int, strip: Strip, stops: list[int], tab_quads: int, seam: int = 0) -> list[Segment]:
    """Segments from ``seam`` ending at ``stops`` (last = seam + n), with lap tabs where a joint follows."""
    n = strip.n_quads
    starts = [seam] + stops[:-1]
    out = []
    for i, (a, b) in enumerate(zip(starts, stops)):
        if b < seam + n:
            nxt = stops[i + 1] - b
            tab, closure = min(tab_quads, nxt), False
        elif strip.closed and n > 1:
            tab, closure = min(tab_quads, stops[0] - seam if len(stops) > 1 else n - 1), True
        else:
            tab, closure = 0, False
        out.append(Segment(strip_index, i, len(stops), a, b, tab, closure))
    return out


def _tab(n: int, closed: bool, a: int, length: int, tab_quads: int) -> int:
    if closed:
        return min(tab_quads, n - length if length < n else n - 1)  # a whole ring laps its own start
    return min(tab_quads, n - a - length)


def _piece(n: int, closed: bool, a: int, length: int, tab_quads: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions and tab flags of ``length`` quads from ``a`` with the tab a following joint gives them."""
    tab = _tab(n, closed, a, length, tab_quads)
    return (a + np.arange(length + tab)) % n, np.arange(length + tab) >= length


def plan_segments(strip_index: int, strip: Strip, tab_quads: int, measure: Measure, sizes: Sizes,
                  tag: str = "", piece_cost: float | None = None) -> list[Segment]:
    """Fewest segments of a strip that pass ``measure``; among those, the least total size. With a
    ``piece_cost`` (mm², the size a splice is worth) a strip that must be cut goes into the
    segments of least total size plus ``piece_cost`` each, however many.

    ``measure(positions, is_tab)`` gives (None, minimum-rectangle area) when the developed piece
    is a simple polygon that fits the bay, else (the reason, 0). ``sizes(positions)`` estimates
    both for each leading run of the chain (1, 2, ... cells) at once. A strip that fits whole is
    one segment (a ring that fits so closes at quad 0); otherwise the cuts, and a ring's seam, go
    where the cover is cheapest (one piece, if a ring fits whole at another seam): estimates
    first, then measured pieces, until the cheapest cover is all measured. Raises PartError when
    a single quad (with its tab) fails.
    """
    n = strip.n_quads
    if tab_quads < 1:
        raise PartError(f"closure/splice tabs need at least one quad, got {tab_quads}")
    whole = _segments(strip_index, strip, [n], tab_quads)
    if measure(*whole[0].positions(n))[0] is None:
        return whole
    closed = strip.closed and n > 1
    cost: dict[tuple[int, int], int] = {}
    for a in range(n):
        area, ok = sizes((a + np.arange(n + min(tab_quads, n - 1) if closed else n - a)) % n)
        for k in range(1, n + 1 if closed else n - a + 1):
            j = k + _tab(n, closed, a, k, tab_quads) - 1
            if ok[j]:
                cost[a, k] = int(round(float(area[j])))
    exact: set[tuple[int, int, int]] = set()  # (start, length, tab) measured as cut
    while True:
        best = _cheapest_cover(n, closed, cost, piece_cost)
        if best is None:  # the estimates barred a single quad: measure them all
            for a in range(n):
                why, c = measure(*_piece(n, closed, a, 1, tab_quads))
                if why:
                    raise PartError(
                        f"part {tag or strip_index} cannot be cut: quad {a + 1} with its lap tab alone {why} -- "
                        "use a larger sheet (sheet.width/height, smaller sheet.margin) or a finer, smoother mesh"
                    )
                cost[a, 1] = int(round(c))
                exact.add((a, 1, _tab(n, closed, a, 1, tab_quads)))
            continue
        segs = _segments(strip_index, strip, best[1], tab_quads, best[0])
        fresh = [g for g in segs if (g.start % n, g.stop - g.start, g.tab) not in exact]
        if not fresh:
            return segs
        for g in fresh:
            key = (g.start % n, g.stop - g.start)
            why, c = measure(*g.positions(n))
            exact.add((*key, g.tab))
            if why:
                del cost[key]
            else:
                cost[key] = int(round(c))


def _cheapest_cover(n: int, closed: bool, cost: dict[tuple[int, int], int],
                    piece_cost: float | None = None) -> tuple[int, list[int]] | None:
    """(seam, stops) of the fewest feasible pieces covering the strip, then the least total cost,
    then the lowest positions; pieces are ``cost`` keys (start mod n, length). With a
    ``piece_cost``, the least total cost plus that much per piece comes first, then the fewest
    pieces."""
    longest = max((length for _, length in cost), default=0)
    price = 0 if piece_cost is None else int(round(piece_cost))
    seams = range(min(n, longest)) if closed else range(1)
    best: tuple | None = None
    for seam in seams:  # every cover of a ring cuts somewhere before its longest piece ends
        reach: list[tuple | None] = [None] * (n + 1)
        reach[0] = (0, 0, ())
        for m in range(1, n + 1):
            for length in range(1, min(m, longest) + 1):
                prev = reach[m - length]
                c = cost.get(((seam + m - length) % n, length))
                if prev is None or c is None:
                    continue
                cand = ((prev[0] + 1, prev[1] + c) if piece_cost is None else (prev[0] + c + price, prev[1] + 1)) \
                    + (prev[2] + (seam + m,),)
                if reach[m] is None or cand < reach[m]:
                    reach[m] = cand
        if reach[n] is not None:
            cand = (reach[n][0], reach[n][1], seam, reach[n][2])
            if best is None or cand < best:
                best = cand
    return None if best is None else (best[2], list(best[3]))


def lap_cells(strip: Strip, segments: list[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Faces and exit edges of every quad a tab laps over."""
    pos = np.concatenate([s.positions(strip.n_quads)[0][s.stop - s.start:] for s in segments] + [np.zeros(0, np.int64)])
    pos = pos.astype(np.int64)
    return strip.faces[pos], strip.exits[pos]
