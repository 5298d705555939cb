"""Assembly order: every strip once, every rivet once, nothing floats, joins close the structure."""

from __future__ import annotations

from collections import Counter

import numpy as np
from assemblykit import kit_from_faces, occa_assembly, random_kit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from occa_build.assembly.groups import GroupingError, partition
from occa_build.assembly.sequence import plan
from occa_build.geometry.topologies import coaxial_rings


def _check_plan(kit, grouping, p):
    strips = Counter(s for st in p.steps for s in st.strips)
    assert sorted(strips) == list(range(kit.n_strips))
    assert set(strips.values()) == {1}
    rivets = Counter([r for st in p.steps for r in st.rivets] + [r for j in p.joins for r in j.rivets])
    assert sorted(rivets) == list(range(kit.n_rivets))
    assert set(rivets.values()) <= {1}
    inner = kit.is_inner
    for g in grouping.groups:
        steps = p.group_steps(g.index)
        assert [s.number for s in steps] == list(range(1, len(steps) + 1))
        placed: set[int] = set()
        done = 0
        for st in steps:
            new = set(st.strips)
            assert all(grouping.strip_group[s] == g.index for s in new)
            ends = [(int(kit.rivet_inner[r]), int(kit.rivet_outer[r])) for r in range(kit.n_rivets)]
            if st.number > 1:
                for s in new:
                    held = [b if a == s else a for a, b in ends if s in (a, b) and (b if a == s else a) in placed]
                    assert held, f"{kit.tags[s]} floats in group {g.index + 1} step {st.number}"
                    assert all(inner[h] != inner[s] for h in held)
            expected = [r for r, (a, b) in enumerate(ends)
                        if grouping.strip_group[a] == grouping.strip_group[b] == g.index
                        and (a in new or b in new) and {a, b} <= placed | new]
            assert sorted(st.rivets) == expected
            placed |= new
            done += len(st.rivets)
            assert st.group_done == done
        assert done == len(g.rivets) == steps[-1].group_total
    joined = {p.first_group}
    for j in p.joins:
        for r in j.rivets:
            ga, gb = grouping.strip_group[kit.rivet_inner[r]], grouping.strip_group[kit.rivet_outer[r]]
            assert {ga, gb} & {j.group} and ({ga, gb} - {j.group}) <= joined
        joined.add(j.group)
    assert joined == set(range(len(grouping.groups)))


def test_occa_plan_covers_everything_and_holds_strips_by_two_rivets():
    kit, grouping, p, _ = occa_assembly()
    _check_plan(kit, grouping, p)
    assert all(1 <= len(s.strips) <= 4 for s in p.steps)
    later = [s for s in p.steps if s.number > 1]
    two = sum(len(s.rivets) >= 2 * len(s.strips) for s in later)
    assert two >= 0.9 * len(later)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ni=hs.integers(1, 8), no=hs.integers(1, 8), extra=hs.lists(hs.tuples(hs.integers(0, 40), hs.integers(0, 40)),
       max_size=25), n=hs.integers(1, 3), seed=hs.integers(0, 10_000), batch=hs.integers(1, 4))
def test_random_strip_graphs(ni, no, extra, n, seed, batch):
    kit = random_kit(ni, no, np.array(extra, np.int64).reshape(-1, 2), seed)
    try:
        grouping = partition(kit, n, (5000.0, 5000.0, 5000.0), tolerance=1.0)
    except GroupingError:
        return
    _check_plan(kit, grouping, plan(kit, grouping, max_strips=batch, max_rivets=8))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(around=hs.sampled_from([4, 6, 8, 10]), along=hs.integers(1, 5), rings=hs.integers(2, 3),
       n=hs.integers(1, 3))
def test_random_small_quad_meshes(around, along, rings, n):
    base = coaxial_rings([(300.0 * k, 200.0 + 50.0 * (k % 2)) for k in range(rings)], around, along)
    kit = kit_from_faces(base.mesh.vertices, base.mesh.faces)
    try:
        grouping = partition(kit, n, (5000.0, 5000.0, 5000.0), tolerance=1.0)
    except GroupingError:
        return
    _check_plan(kit, grouping, plan(kit, grouping))
