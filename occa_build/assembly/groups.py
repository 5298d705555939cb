"""Pre-assembly groups: connected, mass-balanced parts of the strip graph that fit a transport box.

Every rivet between two groups is a join made on site, so the partition minimises those. Start
partitions come from region growing (lightest group grows first, best-riveted strip, or first
the strips that keep it in the box) from farthest-point seeds
and from seeds spread around the centre of mass in plan at a few rotations, and from
recursive spectral bisection at mass quantiles; each is refined by single-strip boundary moves
that keep groups connected, and the best by (box excess, balance excess, cut rivets, mass
spread) wins. Everything is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from occa_build.assembly.boxes import BoxFit, best_fit, bounds_fit, hull_points, quick_over, quick_over_many
from occa_build.assembly.graph import rivet_matrix
from occa_build.assembly.kit import Kit, KitError


class GroupingError(KitError):
    """No partition meets the group count, balance and box limits."""


@dataclass(frozen=True)
class Group:
    """One pre-assembly group: its strips, the rivets inside it, mass (kg) and best box."""

    index: int
    strips: tuple[int, ...]
    rivets: tuple[int, ...]
    mass: float
    box: BoxFit


@dataclass(frozen=True)
class Grouping:
    """All groups, each strip's group, and the rivets that join groups on site."""

    groups: tuple[Group, ...]
    strip_group: np.ndarray
    cut_rivets: tuple[int, ...]
    box: tuple[float, float, float]
    tolerance: float

    @property
    def spread(self) -> float:
        """Heaviest over lightest group mass, minus one."""
        m = [g.mass for g in self.groups]
        return max(m) / min(m) - 1.0


@dataclass
class _State:
    """Arrays shared by the search: rivet matrix, masses, hull points (all, by strip, and their
    bounds by strip), limits, and the best boxes found so far by group."""

    m: sp.csr_matrix
    mass: np.ndarray
    points: np.ndarray
    point_strip: np.ndarray
    strip_points: list[np.ndarray]
    strip_lo: np.ndarray
    strip_hi: np.ndarray
    box: np.ndarray
    n: int
    tol: float
    fits: dict[bytes, BoxFit] = field(default_factory=dict)

    def group_points(self, assign: np.ndarray, g: int) -> np.ndarray:
        """Hull points of the strips in group ``g``."""
        return self.points[assign[self.point_strip] == g]

    def group_fit(self, assign: np.ndarray, g: int) -> BoxFit:
        """:func:`best_fit` of group ``g``, remembered by its strips."""
        key = np.flatnonzero(assign == g).tobytes()
        if key not in self.fits:
            self.fits[key] = best_fit(self.group_points(assign, g), self.box)
        return self.fits[key]

    def cost(self, assign: np.ndarray) -> tuple[float, float, int, float]:
        """(box excess mm, balance excess, cut rivets, mass spread): smaller is better, in order."""
        masses = np.bincount(assign, self.mass, minlength=self.n)
        over = sum(quick_over(self.group_points(assign, g), self.box) for g in range(self.n))
        bal, spread = self.balance(masses)
        return (round(float(over), 3), bal, self._cut(assign), spread)

    def balance(self, masses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(excess over the tolerance, spread) of heaviest over lightest group, minus one;
        for each row of a (K, n) ``masses`` too."""
        spread = masses.max(axis=-1) / np.maximum(masses.min(axis=-1), 1e-300) - 1.0
        return np.round(np.maximum(0.0, spread - self.tol), 9), np.round(spread, 9)

    def _cut(self, assign: np.ndarray) -> int:
        c = self.m.tocoo()
        return int(c.data[assign[c.row] != assign[c.col]].sum() // 2)


def _state(kit: Kit, n: int, box: tuple[float, float, float], tol: float) -> _State:
    m = rivet_matrix(kit)
    pts = [hull_points(kit.points(i)) for i in range(kit.n_strips)]
    return _State(m, kit.mass, np.concatenate(pts),
                  np.repeat(np.arange(kit.n_strips), [len(p) for p in pts]), pts,
                  np.stack([p.min(axis=0) for p in pts]), np.stack([p.max(axis=0) for p in pts]),
                  np.asarray(box, np.float64), n, tol)


def _check_possible(kit: Kit, st: _State) -> None:
    """Raise GroupingError for limits no partition can meet."""
    s, n = kit.n_strips, st.n
    if n > s:
        raise GroupingError(f"{n} groups asked for but the kit has only {s} strips")
    k, _ = connected_components(st.m, directed=False)
    if k > 1:
        raise GroupingError(f"the strips form {k} separate pieces (no rivets between them); "
                            "assembly groups need one connected structure")
    total = float(st.mass.sum())
    heaviest = int(np.argmax(st.mass))
    cap = total * (1.0 + st.tol) / (n + st.tol)
    if n > 1 and st.mass[heaviest] > cap:
        raise GroupingError(
            f"strip {kit.tags[heaviest]} alone weighs {st.mass[heaviest]:.2f} kg, more than a group may "
            f"({cap:.2f} kg) for {n} groups within {st.tol:.0%} of each other; use fewer groups")
    alone = quick_over_many([kit.points(i) for i in range(s)], st.box)
    for i in np.flatnonzero(alone > 0.0):
        fit = best_fit(kit.points(i), st.box)
        if not fit.fits:
            e = fit.extents
            raise GroupingError(
                f"strip {kit.tags[i]} alone needs {e[0]:.0f} x {e[1]:.0f} x {e[2]:.0f} mm, more than the "
                f"{st.box[0]:.0f} x {st.box[1]:.0f} x {st.box[2]:.0f} mm transport box; no group can hold it")


def _farthest_seeds(centroids: np.ndarray, mass: np.ndarray, n: int, first: int) -> list[int]:
    """``n`` strips spread out in space: the ``first``-th farthest from the centre of mass, then farthest-point."""
    com = (centroids * mass[:, None]).sum(axis=0) / mass.sum()
    order = np.lexsort((np.arange(len(mass)), -np.linalg.norm(centroids - com, axis=1)))
    seeds = [int(order[first % len(order)])]
    d = np.linalg.norm(centroids - centroids[seeds[0]], axis=1)
    for _ in range(n - 1):
        nxt = int(np.argmax(d))
        seeds.append(nxt)
        d = np.minimum(d, np.linalg.norm(centroids - centroids[nxt], axis=1))
    return seeds


def _angular_seeds(centroids: np.ndarray, mass: np.ndarray, n: int, turn: float) -> list[int]:
    """The outermost strip in plan toward each of ``n`` directions around the centre of mass,
    the directions rotated by ``turn`` of the angle between them."""
    com = (centroids * mass[:, None]).sum(axis=0) / mass.sum()
    seeds: list[int] = []
    for j in range(n):
        a = 2.0 * np.pi * (j + turn) / n
        reach = (centroids[:, :2] - com[:2]) @ np.array([np.cos(a), np.sin(a)])
        order = np.lexsort((np.arange(len(reach)), -np.round(reach, 6)))
        seeds.append(int(next(x for x in order if x not in seeds)))
    return seeds


def _grow(st: _State, centroids: np.ndarray, seeds: list[int], boxed: bool) -> np.ndarray:
    """Region growing: the lightest group with a frontier takes its best frontier strip.

    Best = most rivets to the group, then nearest its centre; with ``boxed``, strips that keep
    the group inside the box come first.
    """
    s = len(st.mass)
    assign = np.full(s, -1, np.int64)
    masses = np.zeros(st.n)
    sums = np.zeros((st.n, 3))
    counts = np.zeros(st.n)
    link = np.zeros((st.n, s))
    hulls: list[np.ndarray] = [np.zeros((0, 3))] * st.n
    lo, hi = np.full((st.n, 3), np.inf), np.full((st.n, 3), -np.inf)

    def take(g: int, k: int) -> None:
        assign[k] = g
        masses[g] += st.mass[k]
        sums[g] += centroids[k]
        counts[g] += 1
        row = slice(st.m.indptr[k], st.m.indptr[k + 1])
        np.add.at(link[g], st.m.indices[row], st.m.data[row])
        if boxed:
            hulls[g] = hull_points(np.concatenate([hulls[g], st.strip_points[k]]))
            lo[g] = np.minimum(lo[g], st.strip_lo[k])
            hi[g] = np.maximum(hi[g], st.strip_hi[k])

    for g, k in enumerate(seeds):
        take(g, k)
    while (assign < 0).any():
        touch = (link > 0) & (assign < 0)
        live = np.flatnonzero(touch.any(axis=1))
        g = int(live[np.argmin(masses[live])])
        cand = np.flatnonzero(touch[g])
        dist = np.linalg.norm(centroids[cand] - sums[g] / counts[g], axis=1)
        keys = [cand, dist, -link[g, cand]]
        if boxed:
            over = np.zeros(len(cand))
            out = ~bounds_fit(np.minimum(lo[g], st.strip_lo[cand]), np.maximum(hi[g], st.strip_hi[cand]), st.box)
            over[out] = quick_over_many([np.concatenate([hulls[g], st.strip_points[k]]) for k in cand[out]], st.box)
            keys.append(np.array([round(float(x), 1) for x in over]))
        take(g, int(cand[np.lexsort(tuple(keys))[0]]))
    return assign


def _fiedler(m: sp.csr_matrix) -> np.ndarray:
    """Fiedler vector of the weighted Laplacian, sign fixed so its largest entry is positive."""
    a = m.toarray().astype(np.float64)
    lap = np.diag(a.sum(axis=1)) - a
    _, vecs = np.linalg.eigh(lap)
    v = vecs[:, 1] if len(a) > 1 else np.zeros(len(a))
    i = int(np.argmax(np.abs(v))) if len(v) else 0
    return v * (1.0 if not len(v) or v[i] >= 0 else -1.0)


def _bisect(st: _State, strips: np.ndarray, n: int, assign: np.ndarray, first: int) -> None:
    """Recursive spectral bisection of ``strips`` into ``n`` groups at mass quantiles."""
    if n == 1:
        assign[strips] = first
        return
    v = _fiedler(st.m[strips][:, strips])
    order = strips[np.lexsort((strips, v))]
    cum = np.cumsum(st.mass[order])
    left = n // 2
    k = int(np.searchsorted(cum, cum[-1] * left / n))
    k = min(max(k, left), len(order) - (n - left))
    _bisect(st, np.sort(order[:k]), left, assign, first)
    _bisect(st, np.sort(order[k:]), n - left, assign, first + left)


def _make_connected(st: _State, assign: np.ndarray) -> np.ndarray:
    """Give every stray piece of a group (all but its heaviest component) to its best-linked neighbour."""
    assign = assign.copy()
    for _ in range(len(assign)):
        moved = False
        for g in range(st.n):
            idx = np.flatnonzero(assign == g)
            k, lab = connected_components(st.m[idx][:, idx], directed=False)
            if k <= 1:
                continue
            keep = int(np.argmax(np.bincount(lab, st.mass[idx])))
            for c in range(k):
                if c == keep:
                    continue
                piece = idx[lab == c]
                w = np.asarray(st.m[piece].sum(axis=0)).ravel()
                links = np.bincount(assign, w, minlength=st.n)
                links[g] = -1
                assign[piece] = int(np.argmax(links))
                moved = True
            break
        if not moved:
            return assign
    return assign


@dataclass(frozen=True)
class _Part:
    """One group during refinement: its hull points and their strips, its hull, quick box excess
    and bounds, and the strips it cannot give away (its cut vertices, or its only strip)."""

    points: np.ndarray
    owner: np.ndarray
    hull: np.ndarray
    over: float
    lo: np.ndarray
    hi: np.ndarray
    stuck: frozenset[int]


def _part(st: _State, assign: np.ndarray, g: int, nbrs: list[list[int]]) -> _Part:
    """Group ``g`` of ``assign``; ``nbrs`` lists each strip's riveted neighbours."""
    inside = assign[st.point_strip] == g
    pts = st.points[inside]
    hull = hull_points(pts)
    members = np.flatnonzero(assign == g).tolist()
    stuck = set(members) if len(members) == 1 else _cut_vertices(nbrs, members)
    return _Part(pts, st.point_strip[inside], hull, quick_over(hull, st.box), pts.min(axis=0), pts.max(axis=0),
                 frozenset(stuck))


def _cut_vertices(nbrs: list[list[int]], members: list[int]) -> set[int]:
    """Articulation points of the subgraph induced by ``members`` (iterative Tarjan)."""
    inside = set(members)
    depth: dict[int, int] = {}
    low: dict[int, int] = {}
    cuts: set[int] = set()
    for root in members:
        if root in depth:
            continue
        depth[root] = low[root] = len(depth)
        children = 0
        stack = [(root, -1, iter(nbrs[root]))]
        while stack:
            v, parent, rest = stack[-1]
            for w in rest:
                if w == parent or w not in inside:
                    continue
                if w in depth:
                    low[v] = min(low[v], depth[w])
                else:
                    depth[w] = low[w] = len(depth)
                    stack.append((w, v, iter(nbrs[w])))
                    break
            else:
                stack.pop()
                if stack:
                    u = stack[-1][0]
                    low[u] = min(low[u], low[v])
                    if u == root:
                        children += 1
                    elif low[v] >= depth[u]:
                        cuts.add(u)
        if children > 1:
            cuts.add(root)
    return cuts


def _before(keys: list[np.ndarray], ref: tuple) -> np.ndarray:
    """Where the rows of ``keys`` (most significant first) sort strictly before the tuple ``ref``."""
    less = np.zeros(len(keys[0]), bool)
    tie = np.ones(len(keys[0]), bool)
    for k, r in zip(keys, ref):
        less |= tie & (k < r)
        tie &= k == r
    return less


def _refine(st: _State, assign: np.ndarray, max_moves: int = 5000) -> np.ndarray:
    """Steepest-descent single-strip moves between neighbouring groups, keeping groups connected.

    All moves of a step are scored at once. The box test runs only for moves that could win:
    axis-aligned bounds of the grown group first, its PCA box only if those do not fit; box
    excesses of groups the last move left alone are kept.
    """
    assign = assign.copy()
    cost = st.cost(assign)
    s_n, n = len(assign), st.n
    nbrs = [x.tolist() for x in np.split(st.m.indices, st.m.indptr[1:-1])]
    rivets = st.m.tocoo()
    parts = [_part(st, assign, g, nbrs) for g in range(n)]
    grown = np.full((s_n, n), np.nan)
    shrunk = np.full(s_n, np.nan)
    for _ in range(max_moves):
        over = np.array([p.over for p in parts])
        total = float(over.sum())
        stuck = np.zeros(s_n, bool)
        stuck[[x for p in parts for x in p.stuck]] = True
        w = np.bincount(rivets.row * n + assign[rivets.col], rivets.data, minlength=s_n * n).reshape(s_n, n)
        open_ = (w > 0) & ~stuck[:, None]
        open_[np.arange(s_n), assign] = False
        s, g = np.nonzero(open_)
        if not len(s):
            return assign
        own, rows = assign[s], np.arange(len(s))
        mm = np.repeat(np.bincount(assign, st.mass, minlength=n)[None], len(s), axis=0)
        mm[rows, own] -= st.mass[s]
        mm[rows, g] += st.mass[s]
        bal, spread = st.balance(mm)
        cut = (cost[2] + w[s, own] - w[s, g]).astype(np.int64)
        hopeful = _before([np.round(total - over[own] - over[g], 3), bal, cut, spread], cost)
        lo, hi = np.stack([p.lo for p in parts]), np.stack([p.hi for p in parts])
        fits = bounds_fit(np.minimum(lo[g], st.strip_lo[s]), np.maximum(hi[g], st.strip_hi[s]), st.box)
        need = hopeful & ~fits & np.isnan(grown[s, g])
        ks, kg = s[need], g[need]
        kd = np.unique(s[hopeful & (over[own] != 0.0) & np.isnan(shrunk[s])])
        sets = [np.concatenate([parts[b].hull, st.strip_points[a]]) for a, b in zip(ks, kg)]
        sets += [parts[assign[a]].points[parts[assign[a]].owner != a] for a in kd]
        fresh = quick_over_many(sets, st.box)
        grown[ks, kg] = fresh[:len(ks)]
        shrunk[kd] = fresh[len(ks):]
        o_g = np.where(fits, 0.0, grown[s, g])
        o_own = np.where(over[own] == 0.0, 0.0, shrunk[s])
        c0 = np.round(total - over[own] - over[g] + o_own + o_g, 3)
        win = np.flatnonzero(hopeful & _before([c0, bal, cut, spread], cost))
        if not len(win):
            return assign
        i = int(win[np.lexsort((win, spread[win], cut[win], bal[win], c0[win]))[0]])
        a, b, was = int(s[i]), int(g[i]), int(own[i])
        assign[a] = b
        cost = (float(c0[i]), float(bal[i]), int(cut[i]), float(spread[i]))
        for h in (was, b):
            parts[h] = _part(st, assign, h, nbrs)
            grown[:, h] = np.nan
            shrunk[assign == h] = np.nan
    return assign


def _relabel(st: _State, assign: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Number groups by height of their centre of mass (top first), then x, then y."""
    com = np.stack([(centroids[assign == g] * st.mass[assign == g, None]).sum(axis=0)
                    / st.mass[assign == g].sum() for g in range(st.n)])
    order = np.lexsort((np.round(com[:, 1], 3), np.round(com[:, 0], 3), -np.round(com[:, 2], 3)))
    rank = np.empty(st.n, np.int64)
    rank[order] = np.arange(st.n)
    return rank[assign]


def partition(kit: Kit, n_groups: int = 4, box: tuple[float, float, float] = (2000.0, 1200.0, 1000.0),
              tolerance: float = 0.15, starts: int = 3) -> Grouping:
    """Split the kit into ``n_groups`` connected groups within ``tolerance`` mass of each other.

    Groups must fit ``box`` (mm, any order) in some orientation; among partitions that do,
    the one with the fewest rivets between groups wins. ``starts`` rotations of the plan seeds
    are tried (each grown two ways). Raises GroupingError when impossible.
    """
    if n_groups < 1:
        raise GroupingError("need at least one group")
    st = _state(kit, n_groups, box, tolerance)
    _check_possible(kit, st)
    centroids = kit.centroids()
    candidates = []
    if n_groups == 1:
        candidates.append(np.zeros(kit.n_strips, np.int64))
    else:
        seed_sets = [_farthest_seeds(centroids, st.mass, n_groups, 0)]
        seed_sets += [_angular_seeds(centroids, st.mass, n_groups, k / starts) for k in range(starts)]
        for seeds in dict.fromkeys(tuple(x) for x in seed_sets):
            candidates += [_grow(st, centroids, list(seeds), boxed) for boxed in (False, True)]
        spectral = np.zeros(kit.n_strips, np.int64)
        _bisect(st, np.arange(kit.n_strips), n_groups, spectral, 0)
        candidates.append(_make_connected(st, spectral))
    done = {a.tobytes(): a for a in candidates}
    done = {k: _refine(st, a) for k, a in done.items()}
    refined = [done[a.tobytes()] for a in candidates]
    costs = [_exact_cost(st, a) for a in refined]
    best = min(range(len(costs)), key=lambda i: (costs[i], i))
    return _report(kit, st, _relabel(st, refined[best], centroids))


def _exact_cost(st: _State, assign: np.ndarray) -> tuple[float, float, int, float]:
    """Like ``_State.cost`` but with the box excess of :func:`best_fit` (minimum-volume frame too)."""
    over = sum(st.group_fit(assign, g).excess for g in range(st.n))
    _, bal, cut, spread = st.cost(assign)
    return (round(float(over), 3), bal, cut, spread)


def _report(kit: Kit, st: _State, assign: np.ndarray) -> Grouping:
    """Groups with their rivets, masses and boxes; GroupingError if a limit is still broken."""
    gi, go = assign[kit.rivet_inner], assign[kit.rivet_outer]
    groups = []
    for g in range(st.n):
        strips = np.flatnonzero(assign == g)
        fit = st.group_fit(assign, g)
        groups.append(Group(g, tuple(strips.tolist()), tuple(np.flatnonzero((gi == g) & (go == g)).tolist()),
                            float(st.mass[strips].sum()), fit))
    result = Grouping(tuple(groups), assign, tuple(np.flatnonzero(gi != go).tolist()),
                      tuple(float(x) for x in st.box), st.tol)
    b = st.box
    bad = [g for g in groups if not g.box.fits]
    if bad:
        e = bad[0].box.extents
        raise GroupingError(
            f"no split into {st.n} connected, balanced groups fits the {b[0]:.0f} x {b[1]:.0f} x {b[2]:.0f} mm "
            f"box: the best found still has group {bad[0].index + 1} at {e[0]:.0f} x {e[1]:.0f} x {e[2]:.0f} mm; "
            "use more groups or a bigger box")
    if st.n > 1 and result.spread > st.tol + 1e-9:
        m = sorted(g.mass for g in groups)
        raise GroupingError(
            f"no split into {st.n} connected groups found within {st.tol:.0%} mass of each other (best: "
            f"{m[0]:.1f} to {m[-1]:.1f} kg); use fewer groups or a larger box")
    return result
