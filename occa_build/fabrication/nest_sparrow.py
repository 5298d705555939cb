"""One sheet's parts laid out afresh by sparrow (the ``spyrrow`` binding): strip packing with
overlap minimisation, which can slide and turn every part of a full sheet to make room for one
more, where our constructive passes only ever add parts to the free space.

The sheet is a strip as wide as its short usable side; the parts fit the sheet when the strip they
need is no longer than its long usable side. Sparrow keeps its separation from the strip's walls as
well as between parts, so the strip it is given is wider and longer by that much on each side (the
sheet's margin already keeps parts off its edge). A fixed seed, one worker and a budget of
evaluations (never of time) make every answer the same on every machine of one CPU architecture.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from occa_build.fabrication.nest_geometry import transform

SEED = 20230
EVALUATIONS = 50000  # sparrow's candidate placements per layout attempt (about 1 s on Occa's sheets)
PROBE_EVALUATIONS = 1  # sparrow's first, greedy layout and at most one separation: a cheap guess at the length needed
TIME_LIMIT = 3600  # s; never reached at EVALUATIONS, so the evaluation budget alone ends a run
SEPARATION_EPS = 0.02  # mm added to the spacing: sparrow's coordinates are single precision


def strip_orientations(outline: np.ndarray, candidates: Sequence[float], strip: tuple[float, float]) -> list[float]:
    """The candidate angles (degrees, strip frame) at which the part fits a strip of length
    ``strip[0]`` and width ``strip[1]``, rounded and without repeats."""
    keep = []
    for a in sorted({round(float(a) % 360.0, 6) for a in candidates}):
        q = transform(outline, a, (0.0, 0.0))
        ext = q.max(axis=0) - q.min(axis=0)
        if ext[0] <= strip[0] - 2 * SEPARATION_EPS and ext[1] <= strip[1] - 2 * SEPARATION_EPS:
            keep.append(a)
    return keep


def solve(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
          gap: float, evaluations: int = EVALUATIONS) -> tuple[float, list[tuple[float, np.ndarray]] | None]:
    """The strip length sparrow needs for the outlines over the strip's length (inf if it finds no
    first placement for some part), and their poses (angle in degrees, then translation) inside the
    strip [0, strip[0]] x [0, strip[1]], at least ``gap`` apart, when that is at most 1. The caller
    checks the exact geometry."""
    import spyrrow

    items = [spyrrow.Item(str(k), [(float(x), float(y)) for x, y in outline], demand=1,
                          allowed_orientations=[float(a) for a in oris])
             for k, (outline, oris) in enumerate(zip(outlines, orientations))]
    wall = float(gap)  # sparrow keeps gap + SEPARATION_EPS from its walls: SEPARATION_EPS from the sheet's
    instance = spyrrow.StripPackingInstance("sheet", float(strip[1]) + 2 * wall, items)
    config = spyrrow.StripPackingConfig(total_computation_time=TIME_LIMIT, min_items_separation=gap + SEPARATION_EPS,
                                        seed=SEED, num_workers=1, max_evaluations=evaluations)
    try:
        solution = instance.solve(config)
    except RuntimeError:  # no first placement found for some part
        return float("inf"), None
    needed = (solution.width - 2 * wall) / strip[0]
    if solution.width > strip[0] + 2 * wall:
        return needed, None
    poses: list[tuple[float, np.ndarray] | None] = [None] * len(outlines)
    for placed in solution.placed_items:
        poses[int(placed.id)] = (float(placed.rotation), np.array(placed.translation, float) - wall)
    if any(p is None for p in poses):
        return needed, None
    return needed, poses  # type: ignore[return-value]


def lay_out(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
            gap: float, evaluations: int = EVALUATIONS) -> list[tuple[float, np.ndarray]] | None:
    """Poses (angle in degrees, then translation) that put every outline inside the strip
    [0, strip[0]] x [0, strip[1]] at least ``gap`` apart, or None if sparrow finds none."""
    return solve(outlines, orientations, strip, gap, evaluations)[1]
