"""Which sheet layouts to recombine: of a pool of layouts known to fit, at most n (repeats allowed)
that together hold the most part area, by an integer program (HiGHS, through scipy).

A layout is a multiset of congruence classes; a class held by more chosen layouts than it has parts
is held once and the extra places stay empty, so the sheets stay feasible. What the chosen layouts
leave out must then find room on them some other way.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

NODE_LIMIT = 5000  # branch-and-bound nodes: a deterministic bound on the solver's work (never a time limit)
TIE = 1e-3  # the fullness tie-break's weight, against the lightest class's (fullness at most 1 a layout)


def max_cover(patterns: Sequence[Mapping[int, int]], demand: Mapping[int, int], weight: Mapping[int, float],
              sheets: int, held: frozenset[int] = frozenset(),
              fullness: Sequence[float] | None = None) -> list[int] | None:
    """Indices into ``patterns`` (an index once per use) of at most ``sheets`` layouts that hold the
    most ``weight`` of the ``demand`` (class -> parts), every part of the classes in ``held``
    included; None when no choice holds ``held`` or the solver stops without one. Between choices
    that hold as much, the larger sum of ``fullness`` (per layout) wins: fuller layouts leave
    emptier ones, with room for what they leave out."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    classes = sorted(demand)
    if not patterns or not classes:
        return None
    row = {c: k for k, c in enumerate(classes)}
    n, m = len(patterns), len(classes)
    use = np.zeros((m, n))
    for p, pat in enumerate(patterns):
        for c, k in pat.items():
            if c in row:
                use[row[c], p] = k
    need = np.array([demand[c] for c in classes], float)
    low = np.array([need[row[c]] if c in held else 0.0 for c in classes])
    w = np.array([weight[c] for c in classes], float)
    tie = TIE * w[w > 0].min(initial=1.0) / (sheets + 1)
    full = np.zeros(n) if fullness is None else np.asarray(fullness, float)
    objective = np.concatenate([-tie * full, -w])
    constraints = [LinearConstraint(np.hstack([use, -np.eye(m)]), 0.0, np.inf),
                   LinearConstraint(np.concatenate([np.ones(n), np.zeros(m)])[None, :], 0.0, float(sheets))]
    bounds = Bounds(np.concatenate([np.zeros(n), low]), np.concatenate([np.full(n, float(sheets)), need]))
    res = milp(objective, constraints=constraints, integrality=np.ones(n + m), bounds=bounds,
               options={"node_limit": NODE_LIMIT, "mip_rel_gap": 0.0})
    if res.x is None:
        return None
    counts = np.round(res.x[:n]).astype(int)
    return [p for p in range(n) for _ in range(max(0, int(counts[p])))]
