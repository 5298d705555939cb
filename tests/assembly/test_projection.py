"""Painter's-algorithm SVG: path text and the batching that keeps the painter's order."""

from __future__ import annotations

import numpy as np
import pytest

from occa_build.assembly.projection import _subpaths, batches


@pytest.mark.parametrize("k", [3, 4, 5])
def test_subpaths_are_each_polygon_in_integer_units(k):
    rng = np.random.default_rng(k)
    pts = rng.uniform(-300.0, 2300.0, (257, k, 2))
    pts[0, 0] = (-0.5, 2.5)  # halves round to even, as Python's round does
    expect = "".join("M" + "L".join(f"{round(x)} {round(y)}" for x, y in poly) + "Z" for poly in pts.tolist())
    assert _subpaths(pts) == expect
    assert _subpaths(np.zeros((0, k, 2))) == ""


@pytest.mark.parametrize("seed", range(6))
def test_batches_keep_every_overlapping_pair_in_painter_order(seed):
    """Drawn batch by batch, a polygon comes after every earlier (farther) one whose box it
    overlaps: strictly after one of another style, in the same batch or after for its own style."""
    rng = np.random.default_rng(seed)
    n = 400
    lo = rng.uniform(0.0, 100.0, (n, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(0.5, 12.0, (n, 2))], axis=1)
    style = rng.integers(0, 3, n)
    batch = batches(boxes, style)
    i, j = np.triu_indices(n, 1)
    hit = np.all((boxes[i, :2] <= boxes[j, 2:]) & (boxes[j, :2] <= boxes[i, 2:]), axis=1)
    i, j = i[hit], j[hit]
    same = style[i] == style[j]
    assert len(i) > 500 and (~same).any() and same.any()
    assert np.all(batch[i[~same]] < batch[j[~same]])
    assert np.all(batch[i[same]] <= batch[j[same]])
    for b in np.unique(batch):
        assert len(np.unique(style[batch == b])) == 1
    assert len(np.unique(batch)) < n / 4  # most polygons share a path
