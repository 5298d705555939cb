"""One sheet's parts laid out afresh by sparrow (the ``spyrrow`` binding): strip packing with
overlap minimisation, which can slide and turn every part of a full sheet to make room for one
more, where our constructive passes only ever add parts to the free space.

The sheet is a strip as wide as its short usable side; the parts fit the sheet when the strip they
need is no longer than its long usable side. A fixed seed, one worker and a budget of evaluations
(never of time) make every answer the same on every machine of one CPU architecture.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from occa_build.fabrication.nest_geometry import transform

SEED = 20230
EVALUATIONS = 50000  # sparrow's candidate placements per layout attempt (about 1 s on Occa's sheets)
TIME_LIMIT = 3600  # s; never reached at EVALUATIONS, so the evaluation budget alone ends a run
SEPARATION_EPS = 0.02  # mm added to the spacing: sparrow's coordinates are single precision


def strip_orientations(outline: np.ndarray, candidates: Sequence[float], strip: tuple[float, float]) -> list[float]:
    """The candidate angles (degrees, strip frame) at which the part fits a strip of length
    ``strip[0]`` and width ``strip[1]``, rounded and without repeats."""
    keep = []
    for a in sorted({round(float(a) % 360.0, 6) for a in candidates}):
        q = transform(outline, a, (0.0, 0.0))
        ext = q.max(axis=0) - q.min(axis=0)
        if ext[0] <= strip[0] - 1e-6 and ext[1] <= strip[1] - 1e-6:
            keep.append(a)
    return keep


def lay_out(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
            gap: float, evaluations: int = EVALUATIONS) -> list[tuple[float, np.ndarray]] | None:
    """Poses (angle in degrees, then translation) that put every outline inside the strip
    [0, strip[0]] x [0, strip[1]] at least ``gap`` apart, or None if sparrow needs a longer strip.
    The caller checks the exact geometry."""
    import spyrrow

    items = [spyrrow.Item(str(k), [(float(x), float(y)) for x, y in outline], demand=1,
                          allowed_orientations=[float(a) for a in oris])
             for k, (outline, oris) in enumerate(zip(outlines, orientations))]
    instance = spyrrow.StripPackingInstance("sheet", float(strip[1]), items)
    config = spyrrow.StripPackingConfig(total_computation_time=TIME_LIMIT, min_items_separation=gap + SEPARATION_EPS,
                                        seed=SEED, num_workers=1, max_evaluations=evaluations)
    solution = instance.solve(config)
    if solution.width > strip[0]:
        return None
    poses: list[tuple[float, np.ndarray] | None] = [None] * len(outlines)
    for placed in solution.placed_items:
        poses[int(placed.id)] = (float(placed.rotation), np.array(placed.translation, float))
    if any(p is None for p in poses):
        return None
    return poses  # type: ignore[return-value]
