"""Assembly order: steps inside each group, then the order in which groups are joined on site.

A group starts from a seed (two inner and two outer strips riveted into a square where the
strip graph has one, else one crossing pair). Each later step adds one to a few strips of
one colour, each riveted to strips already placed (the other colour holds it), best-held
first and near the previous step: at least ``min_rivets`` rivets per strip when any strip
has that many. Groups are then joined greedily, the next being the one with the most rivets
to those already joined, starting from the group with the most joins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occa_build.assembly.groups import Grouping
from occa_build.assembly.kit import Kit


@dataclass(frozen=True)
class Step:
    """Strips added in one step of a group and the rivets set, with running rivet counts."""

    group: int
    number: int
    strips: tuple[int, ...]
    rivets: tuple[int, ...]
    group_done: int
    group_total: int


@dataclass(frozen=True)
class Join:
    """One group riveted onto the groups already joined (``onto``), with its field rivets."""

    number: int
    group: int
    onto: tuple[int, ...]
    rivets: tuple[int, ...]
    done: int
    total: int


@dataclass(frozen=True)
class Plan:
    """Group steps (group by group, in order) and the joins, which start from ``first_group``."""

    steps: tuple[Step, ...]
    joins: tuple[Join, ...]
    first_group: int

    def group_steps(self, group: int) -> tuple[Step, ...]:
        return tuple(s for s in self.steps if s.group == group)


def _seed(kit: Kit, members: np.ndarray, m: np.ndarray, centroids: np.ndarray) -> list[int]:
    """Two inner and two outer strips crossing each other (a square), nearest the group's middle.

    Falls back to the middle strip and its best-riveted partner, or the middle strip alone.
    """
    inner = kit.is_inner[members]
    mass = kit.mass[members]
    mid = (centroids[members] * mass[:, None]).sum(axis=0) / mass.sum()
    dist = np.linalg.norm(centroids[members] - mid, axis=1)
    order = np.lexsort((members, dist))
    a_local = m > 0
    common = (a_local[:, ~inner].astype(np.int64) @ a_local[:, ~inner].T.astype(np.int64))
    inner_idx = np.flatnonzero(inner)
    outer_idx = np.flatnonzero(~inner)
    for a in order[inner[order]]:
        row = common[a, inner_idx].copy()
        row[inner_idx == a] = 0
        ok = inner_idx[row >= 2]
        if not len(ok):
            continue
        gap = np.linalg.norm(centroids[members[ok]] - centroids[members[a]], axis=1)
        b = int(ok[np.lexsort((members[ok], gap))[0]])
        both = outer_idx[a_local[a, outer_idx] & a_local[b, outer_idx]]
        pair_mid = 0.5 * (centroids[members[a]] + centroids[members[b]])
        both = both[np.lexsort((members[both], np.linalg.norm(centroids[members[both]] - pair_mid, axis=1)))][:2]
        return [int(a), b, int(both[0]), int(both[1])]
    first = int(order[0])
    if not a_local[first].any():
        return [first]
    partners = np.flatnonzero(a_local[first])
    best = partners[np.lexsort((members[partners], -m[first, partners]))[0]]
    return [first, int(best)]


def _group_steps(kit: Kit, members: np.ndarray, group: int, rivets: np.ndarray, centroids: np.ndarray,
                 max_strips: int, max_rivets: int, min_rivets: int) -> list[Step]:
    """Steps of one group (strip indices are global)."""
    local = {int(s): i for i, s in enumerate(members)}
    k = len(members)
    ri = np.array([local[int(s)] for s in kit.rivet_inner[rivets]], np.int64)
    ro = np.array([local[int(s)] for s in kit.rivet_outer[rivets]], np.int64)
    m = np.zeros((k, k), np.int64)
    np.add.at(m, (ri, ro), 1)
    np.add.at(m, (ro, ri), 1)
    inner = kit.is_inner[members]
    placed = np.zeros(k, bool)
    set_ = np.zeros(len(rivets), bool)
    steps: list[Step] = []
    total = len(rivets)
    batch = _seed(kit, members, m, centroids)
    while True:
        placed[batch] = True
        new = placed[ri] & placed[ro] & ~set_
        set_ |= new
        steps.append(Step(group, len(steps) + 1, tuple(int(members[b]) for b in batch),
                          tuple(int(r) for r in rivets[new]), int(set_.sum()), total))
        if placed.all():
            return steps
        link = m[:, placed].sum(axis=1)
        cand = np.flatnonzero(~placed & (link > 0))
        last = centroids[members[batch]].mean(axis=0)
        dist = np.linalg.norm(centroids[members[cand]] - last, axis=1)
        lead_i = np.lexsort((members[cand], dist, -link[cand]))[0]
        lead = int(cand[lead_i])
        need = min(min_rivets, int(link[lead]))
        same = cand[(inner[cand] == inner[lead]) & (link[cand] >= need)]
        near = np.linalg.norm(centroids[members[same]] - centroids[members[lead]], axis=1)
        batch, count = [lead], int(link[lead])
        for s in same[np.lexsort((members[same], near, -link[same]))]:
            if len(batch) >= max_strips:
                break
            if s == lead or count + link[s] > max_rivets:
                continue
            batch.append(int(s))
            count += int(link[s])


def _joins(kit: Kit, grouping: Grouping) -> tuple[list[Join], int]:
    """Greedy join order over the group adjacency (field rivets between groups)."""
    n = len(grouping.groups)
    cut = np.asarray(grouping.cut_rivets, np.int64)
    ga = grouping.strip_group[kit.rivet_inner[cut]]
    gb = grouping.strip_group[kit.rivet_outer[cut]]
    adj = np.zeros((n, n), np.int64)
    np.add.at(adj, (ga, gb), 1)
    np.add.at(adj, (gb, ga), 1)
    first = int(np.lexsort((np.arange(n), -adj.sum(axis=1)))[0])
    joined = np.zeros(n, bool)
    joined[first] = True
    joins: list[Join] = []
    done = 0
    while not joined.all():
        link = adj[:, joined].sum(axis=1)
        link[joined] = -1
        g = int(np.lexsort((np.arange(n), -link))[0])
        mask = ((ga == g) & joined[gb]) | ((gb == g) & joined[ga])
        onto = tuple(int(h) for h in np.flatnonzero(joined & (adj[g] > 0)))
        done += int(mask.sum())
        joins.append(Join(len(joins) + 1, g, onto, tuple(int(r) for r in cut[mask]), done, len(cut)))
        joined[g] = True
    return joins, first


def plan(kit: Kit, grouping: Grouping, max_strips: int = 3, max_rivets: int = 24, min_rivets: int = 2) -> Plan:
    """Steps for every group (in group order) and the join order."""
    centroids = kit.centroids()
    steps: list[Step] = []
    for g in grouping.groups:
        members = np.asarray(g.strips, np.int64)
        steps += _group_steps(kit, members, g.index, np.asarray(g.rivets, np.int64), centroids,
                              max_strips, max_rivets, min_rivets)
    joins, first = _joins(kit, grouping)
    return Plan(tuple(steps), tuple(joins), first)

