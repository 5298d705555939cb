"""Pre-assembly groups: connected, balanced, boxed, few joins, deterministic, clear errors."""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np
import pytest
import trimesh
from assemblykit import OCCA_BOX, occa_assembly, random_kit, tube_kit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from occa_build.assembly.boxes import quick_over, quick_over_many
from occa_build.assembly.groups import GroupingError, partition


def _graph(kit, nodes):
    g = nx.Graph()
    g.add_nodes_from(nodes)
    s = set(nodes)
    g.add_edges_from((int(a), int(b)) for a, b in zip(kit.rivet_inner, kit.rivet_outer) if a in s and b in s)
    return g


def _fits_some_orientation(points, box):
    b = np.sort(box)
    q = points - points.mean(axis=0)
    frames = [np.ptp(points, axis=0), np.ptp(q @ np.linalg.eigh(q.T @ q)[1], axis=0),
              np.asarray(trimesh.bounds.oriented_bounds(points)[1])]
    return any(np.all(np.sort(e) <= b + 1e-6) for e in frames)


def _check(kit, grouping, n, box, tol):
    assert len(grouping.groups) == n
    seen = np.concatenate([g.strips for g in grouping.groups])
    assert sorted(seen.tolist()) == list(range(kit.n_strips))
    for g in grouping.groups:
        assert nx.is_connected(_graph(kit, list(g.strips)))
        assert np.isclose(g.mass, kit.mass[list(g.strips)].sum())
        pts = np.concatenate([kit.points(s) for s in g.strips])
        assert _fits_some_orientation(pts, np.asarray(box))
    gi = grouping.strip_group[kit.rivet_inner]
    go = grouping.strip_group[kit.rivet_outer]
    assert set(grouping.cut_rivets) == set(np.flatnonzero(gi != go).tolist())
    internal = sorted(r for g in grouping.groups for r in g.rivets)
    assert internal == np.flatnonzero(gi == go).tolist()
    masses = [kit.mass[list(g.strips)].sum() for g in grouping.groups]
    assert max(masses) <= (1 + tol) * min(masses) + 1e-9


def test_occa_four_balanced_connected_groups_in_the_box():
    kit, grouping, _, _ = occa_assembly()
    _check(kit, grouping, 4, OCCA_BOX, 0.15)
    assert len(grouping.cut_rivets) < 0.3 * kit.n_rivets


def test_occa_partition_is_deterministic():
    kit, grouping, _, _ = occa_assembly()
    again = partition(kit, 4, OCCA_BOX)
    assert np.array_equal(again.strip_group, grouping.strip_group)
    assert again.cut_rivets == grouping.cut_rivets


def test_groups_too_big_for_the_box_are_refused():
    kit = tube_kit()
    strip_sizes = np.array([np.sort(np.ptp(kit.points(i), axis=0))[::-1] for i in range(kit.n_strips)])
    box = tuple(strip_sizes.max(axis=0) + 1.0)
    with pytest.raises(GroupingError, match="box"):
        partition(kit, 2, box)


def test_strip_too_heavy_for_the_balance():
    kit = tube_kit()
    heavy = kit.mass.copy()
    heavy[3] = 3 * kit.mass.sum()
    with pytest.raises(GroupingError, match=kit.tags[3]):
        partition(dataclasses.replace(kit, mass=heavy), 2, (5000, 5000, 5000))


def test_box_too_small_for_any_strip():
    kit = tube_kit()
    with pytest.raises(GroupingError, match="alone needs"):
        partition(kit, 2, (100.0, 100.0, 100.0))


def test_more_groups_than_strips_and_disconnected_kits():
    kit = random_kit(2, 2, np.zeros((0, 2)), 0)
    with pytest.raises(GroupingError, match="only 4 strips"):
        partition(kit, 5, (5000, 5000, 5000))
    keep = np.arange(kit.n_rivets) != 0
    cut = dataclasses.replace(kit, rivet_centres=kit.rivet_centres[keep], rivet_inner=kit.rivet_inner[keep],
                              rivet_outer=kit.rivet_outer[keep])
    with pytest.raises(GroupingError, match="separate pieces"):
        partition(cut, 2, (5000, 5000, 5000))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ni=hs.integers(2, 9), no=hs.integers(2, 9), extra=hs.lists(hs.tuples(hs.integers(0, 50), hs.integers(0, 50)),
       max_size=30), n=hs.integers(1, 3), seed=hs.integers(0, 10_000))
def test_random_graphs_give_connected_groups_or_a_clear_error(ni, no, extra, n, seed):
    kit = random_kit(ni, no, np.array(extra, np.int64).reshape(-1, 2), seed)
    box = (5000.0, 5000.0, 5000.0)
    try:
        grouping = partition(kit, n, box, tolerance=0.6)
    except GroupingError as e:
        assert "mass" in str(e) or "weighs" in str(e)
        return
    _check(kit, grouping, n, box, 0.6)


def test_batched_quick_over_matches_one_set_at_a_time():
    rng = np.random.default_rng(7)
    box = np.array([900.0, 600.0, 400.0])
    sets = [rng.uniform(-500.0, 1500.0, (int(k), 3)) * rng.uniform(0.1, 1.0, 3) for k in rng.integers(2, 80, 40)]
    corner, (a, b) = rng.uniform(0.0, 1000.0, 3), rng.normal(size=(2, 3))
    sets += [corner + np.outer(rng.uniform(0.0, 1200.0, 15), a),
             corner + np.outer(rng.uniform(0.0, 300.0, 25), a) + np.outer(rng.uniform(0.0, 900.0, 25), b),
             corner[None], np.repeat(corner[None], 4, axis=0), corner + np.array([[0.0, 0.0, 0.0], [700.0, 20.0, 5.0]])]
    got = quick_over_many(sets, box)
    want = np.array([quick_over(s, box) for s in sets])
    assert np.allclose(got, want, rtol=0.0, atol=1e-9)
    assert (want == 0.0).any() and (want > 1.0).any()
    assert len(quick_over_many([], box)) == 0
