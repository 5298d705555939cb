"""The recombination's integer program against a brute force over every choice of layouts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from occa_build.fabrication.nest_cover import max_cover


def _held(chosen, patterns, demand, weight):
    count = {c: 0 for c in demand}
    for p in chosen:
        for c, k in patterns[p].items():
            count[c] += k
    return sum(weight[c] * min(count[c], demand[c]) for c in demand), count


@pytest.mark.parametrize("seed", range(6))
def test_max_cover_holds_as_much_as_the_best_of_every_choice(seed):
    rng = np.random.default_rng(seed)
    classes = list(range(6))
    demand = {c: int(rng.integers(1, 3)) for c in classes}
    weight = {c: float(rng.uniform(0.05, 0.3)) for c in classes}
    patterns = [{int(c): int(rng.integers(1, 3)) for c in rng.choice(classes, int(rng.integers(1, 4)), replace=False)}
                for _ in range(7)]
    for sheets in (1, 2, 3):
        chosen = max_cover(patterns, demand, weight, sheets)
        assert chosen is not None and len(chosen) <= sheets
        best = max(_held(c, patterns, demand, weight)[0]
                   for k in range(sheets + 1) for c in itertools.combinations_with_replacement(range(len(patterns)), k))
        assert _held(chosen, patterns, demand, weight)[0] == pytest.approx(best, abs=1e-9)


def test_max_cover_holds_the_classes_it_is_told_to_or_gives_none():
    patterns = [{0: 1, 1: 1}, {2: 1}, {1: 1, 2: 1}]
    demand, weight = {0: 1, 1: 1, 2: 1}, {0: 0.5, 1: 0.4, 2: 0.1}
    assert sorted(max_cover(patterns, demand, weight, 1)) == [0]  # 0.9 of the 1.0
    chosen = max_cover(patterns, demand, weight, 1, frozenset({2}))
    assert chosen is not None and _held(chosen, patterns, demand, weight)[1][2] == 1
    assert sorted(chosen) == [2]
    assert max_cover(patterns, demand, weight, 1, frozenset({0, 2})) is None  # no one layout holds both
    assert max_cover([], demand, weight, 2) is None
