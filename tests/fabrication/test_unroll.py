"""Unrolling invariants: exact triangles, no mirroring, no self-overlap, fit, splices, closures."""

import itertools
from functools import lru_cache

import numpy as np
import pytest
import shapely

from occa_build.geometry import subdivision, topologies
from occa_build.geometry.relax import relax_minimal
from occa_build.fabrication.closures import PartError
from occa_build.fabrication.fabricate import FabParams, fabricate
from occa_build.fabrication.layers import face_diagonals, face_normals, layer_offset, normals
from occa_build.fabrication.unroll import head_rectangles, min_rectangle, outline, unfold


@lru_cache(maxsize=None)
def mesh(name: str):
    if name == "catenoid":
        base = topologies.catenoid(300.0, 200.0, 24, 4)
    elif name == "long":
        base = topologies.catenoid(300.0, 350.0, 24, 8)
    elif name == "four":
        base = subdivision.catmull_clark(topologies.four_leg_node(1000.0))
    elif name == "six":
        base = subdivision.catmull_clark(topologies.six_leg_node(1000.0))
    x, info = relax_minimal(base.mesh)
    assert info.converged
    return x, base.mesh.faces


@lru_cache(maxsize=None)
def build(name: str, width: float = 1000.0, height: float = 1600.0):
    x, f = mesh(name)
    return x, f, fabricate(x, f, FabParams(bay=(width - 20.0, height - 20.0)))


CASES = [("catenoid",), ("four",), ("six",), ("long", 300.0, 200.0)]


def edge_lengths(t: np.ndarray) -> np.ndarray:
    return np.linalg.norm(t - np.roll(t, -1, axis=1), axis=2)


@pytest.mark.parametrize("case", CASES)
def test_unfolded_triangles_keep_their_3d_edge_lengths(case):
    _, _, fab = build(*case)
    for unf in fab.unfolds:
        l2, l3 = edge_lengths(unf.triangles2d), edge_lengths(unf.triangles3d)
        assert np.all(np.abs(l2 - l3) <= 1e-6 * l3)


@pytest.mark.parametrize("case", CASES)
def test_parts_are_never_mirrored(case):
    x, f, fab = build(*case)
    n = face_normals(x, f)
    for part, unf in zip(fab.parts, fab.unfolds):
        t2 = unf.triangles2d
        a, b = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
        area2 = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        t3 = unf.triangles3d
        n3 = np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0])
        assert np.all(area2 > 0)
        assert np.all(np.einsum("ij,ij->i", n3, n[np.repeat(unf.faces, 2)]) > 0)
        assert shapely.Polygon(part.outline).exterior.is_ccw
        assert part.area() > 0


@pytest.mark.parametrize("case", CASES)
def test_parts_do_not_overlap_themselves_and_fit_the_bay(case):
    _, _, fab = build(*case)
    w, h = (case[1], case[2]) if len(case) > 1 else (1000.0, 1600.0)
    bay = sorted([w - 20.0, h - 20.0])
    for part in fab.parts:
        poly = shapely.Polygon(part.outline)
        assert poly.is_valid, part.id
        rect = np.asarray(poly.minimum_rotated_rectangle.exterior.coords)[:4]
        sides = sorted(np.linalg.norm(np.roll(rect, -1, axis=0) - rect, axis=1)[:2])
        assert sides[0] <= bay[0] + 1e-6 and sides[1] <= bay[1] + 1e-6, part.id
        assert all(poly.contains(shapely.Point(p)) for p in part.holes)


@pytest.mark.parametrize("name, bay", [("four", (980.0, 1580.0)), ("long", (280.0, 180.0))])
def test_two_quad_tabs_keep_every_piece_in_the_bay(name, bay):
    """With two-quad laps a piece's tab depends on the piece after it (shorter when that one is
    one quad): every cut piece, with the tab it really got, is simple and fits the bay."""
    x, f = mesh(name)
    fab = fabricate(x, f, FabParams(bay=bay, tab_quads=2))
    assert any(g.tab == 1 for g in fab.segments) and any(g.tab == 2 for g in fab.segments)
    for part in fab.parts:
        assert shapely.Polygon(part.outline).is_valid, part.id
        short, long = min_rectangle(part.outline)
        assert short <= min(bay) + 1e-6 and long <= max(bay) + 1e-6, part.id


@pytest.mark.parametrize("case", CASES)
def test_holes_map_back_to_their_rivet_axis(case):
    _, _, fab = build(*case)
    rv, t = fab.rivets, 3.0
    for part, unf in zip(fab.parts, fab.unfolds):
        tri, _ = unf.locate(part.holes)
        p3 = unf.to_3d(part.holes)
        r = part.hole_rivets
        d = p3 - rv.centres[r]
        along = np.einsum("ij,ij->i", d, rv.axes[r])
        perp = np.linalg.norm(d - along[:, None] * rv.axes[r], axis=1)
        assert perp.max() < 0.05, part.id
        expected = unf.offsets[tri // 2]
        rel = 0.02 if case[0] in ("catenoid", "long") else 0.15  # coarse nodes: quads fold by ~13 mm
        assert np.all(np.abs(along - expected) < 0.05 + rel * np.abs(expected)), part.id
        assert np.all(np.sign(expected) == (-1 if part.colour == "inner" else 1))
        assert np.all(np.isin(np.abs(expected), [t / 2, 3 * t / 2]))


def test_every_crossing_rivet_has_one_inner_and_one_outer_body_hole():
    x, f, fab = build("catenoid")
    nf = len(f)
    inner = np.concatenate([p.hole_rivets for p in fab.parts if p.colour == "inner"])
    outer = np.concatenate([p.hole_rivets for p in fab.parts if p.colour == "outer"])
    assert np.all(np.bincount(inner[inner < nf], minlength=nf) >= 1)
    assert np.all(np.bincount(outer[outer < nf], minlength=nf) == 1)
    assert sum(len(p.holes) for p in fab.parts) == int(fab.rivets.grip.sum()) == fab.counts["holes"]


@pytest.mark.parametrize("case", [("catenoid",), ("long", 300.0, 200.0)])
def test_segments_partition_each_strip_and_laps_are_counted(case):
    _, f, fab = build(*case)
    n_rings = sum(s.closed for s in fab.strips.strips)
    for i, s in enumerate(fab.strips.strips):
        segs = [g for g in fab.segments if g.strip == i]
        body = np.concatenate([g.positions(s.n_quads)[0][: g.stop - g.start] for g in segs])
        assert np.array_equal(np.sort(body), np.arange(s.n_quads))
        assert all(g.stop == h.start for g, h in zip(segs, segs[1:]))
        assert segs[-1].stop - segs[0].start == s.n_quads
        for g in segs:
            expect_tab = s.closed or g.index < g.count - 1
            assert (g.tab > 0) == expect_tab
            assert g.closure == (s.closed and g.index == g.count - 1)
    c = fab.counts
    assert c["closure_tabs"] == n_rings
    assert c["splices"] == sum(g.count - 1 for g in fab.segments if g.index == 0)
    laps = sum(g.tab for g in fab.segments)
    assert c["rivets"] == len(f) + 2 * laps and c["rivets.lap"] == 2 * laps
    assert c["parts"] == len(fab.segments) == len(fab.parts)
    if case[0] == "long":
        assert c["splices"] > n_rings  # the small bay splits rings and open strips
        assert any(g.count > 1 for g in fab.segments if not fab.strips.strips[g.strip].closed)


@pytest.mark.parametrize("case", [("four",), ("six",)])
def test_head_rectangles_match_each_runs_own_outline(case):
    """The splice planner's one-pass estimate against every run developed and outlined alone."""
    x, f = mesh(*case)
    _, _, fab = build(*case)
    vn, diag = normals(x, f), face_diagonals(x, f)
    for s in fab.strips.strips:
        off = np.full(s.n_quads, layer_offset(s.colour, 3.0))
        sides, ok = head_rectangles(unfold(x, vn, f, diag, s.faces, s.exits, off), 2.0)
        for k in range(1, s.n_quads + 1):
            ring = outline(unfold(x, vn, f, diag, s.faces[:k], s.exits[:k], off[:k]), 2.0)
            assert np.all(np.abs(sides[k - 1] - min_rectangle(ring)) <= 2.0 / 0.6 + 1e-6)
            assert ok[k - 1] == (shapely.Polygon(ring).is_valid and shapely.LinearRing(ring).is_ccw)


def _brute_force_covers(x, f, fab, i, bay):
    """Every way to cut strip ``i`` at quad boundaries, from first principles: (pieces, total
    minimum-rectangle area) of each cover whose pieces (one-quad tabs) are simple and fit the bay."""
    s = fab.strips.strips[i]
    n, vn, diag = s.n_quads, normals(x, f), face_diagonals(x, f)
    body, tab = layer_offset(s.colour, 3.0), layer_offset(s.colour, 3.0, True)
    memo = {}

    def area(a, b):  # quads a .. b-1 (mod n) and the tab quad after them, if any
        if (a, b) not in memo:
            pos = np.arange(a, b + (s.closed or b < n)) % n
            flag = np.arange(len(pos)) >= b - a
            ring = outline(unfold(x, vn, f, diag, s.faces[pos], s.exits[pos], np.where(flag, tab, body), flag), 2.0)
            short, long = min_rectangle(ring)
            ok = shapely.Polygon(ring).is_valid and shapely.LinearRing(ring).is_ccw
            memo[a, b] = short * long if ok and short <= min(bay) and long <= max(bay) else None
        return memo[a, b]

    out = []
    for k in range(1, 5):
        for cuts in itertools.combinations(range(0 if s.closed else 1, n), k if s.closed else k - 1):
            ends = list(cuts) + [cuts[0] + n] if s.closed else [0, *cuts, n]
            pieces = [area(a, b) for a, b in zip(ends, ends[1:])]
            if None not in pieces:
                out.append((k, sum(pieces)))
    return out


@pytest.mark.parametrize("case", [("four", 1000.0, 1600.0), ("six", 1020.0, 1220.0), ("long", 300.0, 200.0)])
def test_splits_have_the_fewest_pieces_and_the_least_rectangle_area(case):
    """Against every possible cut of every split strip (up to 4 pieces): no cover with fewer
    pieces exists, and none with as few has a smaller total rectangle area (to the planner's
    1 % estimate)."""
    x, f, fab = build(*case)
    bay = (case[1] - 20.0, case[2] - 20.0)
    split = sorted({g.strip for g in fab.segments if 1 < g.count <= 4})
    assert split
    for i in split:
        k = sum(g.strip == i for g in fab.segments)
        chosen = sum(np.prod(min_rectangle(p.outline)) for p, g in zip(fab.parts, fab.segments) if g.strip == i)
        covers = _brute_force_covers(x, f, fab, i, bay)
        assert covers and min(c[0] for c in covers) == k
        best = min(c[1] for c in covers if c[0] == k)
        assert chosen <= 1.01 * best, (i, chosen, best)


def test_a_splice_cost_buys_more_pieces_where_they_save_that_much_rectangle_area():
    """With ``splice_cost``, against every cut of every split strip (up to 4 pieces): no cover
    has a smaller total rectangle area plus the cost per piece (to the planner's 1 % estimate),
    and some strips take more than the fewest pieces for it (the default planner fails this)."""
    x, f = mesh("four")
    bay = (980.0, 1580.0)
    price = 0.1 * bay[0] * bay[1]
    _, _, fewest = build("four")
    fab = fabricate(x, f, FabParams(bay=bay, splice_cost=0.1))
    more = 0
    for i in sorted({g.strip for g in fab.segments if g.count > 1}):
        k = sum(g.strip == i for g in fab.segments)
        more += k > sum(g.strip == i for g in fewest.segments)
        chosen = sum(np.prod(min_rectangle(p.outline)) for p, g in zip(fab.parts, fab.segments) if g.strip == i)
        covers = _brute_force_covers(x, f, fab, i, bay)
        best = min(area + price * pieces for pieces, area in covers)
        assert chosen + price * k <= 1.01 * best, (i, k, chosen, best)
    assert more > 0


def test_small_rings_close_on_one_tab():
    base = topologies.catenoid(150.0, 120.0, 16, 3)
    x, _ = relax_minimal(base.mesh)
    f = base.mesh.faces
    fab = fabricate(x, f)
    rings = [g for g in fab.segments if fab.strips.strips[g.strip].closed]
    assert rings and all(g.count == 1 and g.closure and g.tab == 1 for g in rings)
    for g, part in zip(fab.segments, fab.parts):
        s = fab.strips.strips[g.strip]
        if s.closed:
            first = int(s.faces[0])
            assert np.sum(part.hole_rivets == first) == 2  # start quad and the tab lying on it


def test_planar_strips_have_no_distortion_and_report_keys():
    _, _, fab = build("catenoid")
    for d in fab.distortion:
        assert d["nonplanarity_max_mm"] < 1e-6 and d["unused_diagonal_error_max"] < 1e-9
        assert d["rail_geodesic_curvature_max_per_m"] >= 0 and d["length_mm"] > 0
    _, _, fab = build("four")
    assert fab.report["nonplanarity_max_mm"]["max"] > 0.1
    assert max(d["unused_diagonal_error_max"] for d in fab.distortion) > 0


def test_a_bay_smaller_than_one_quad_is_a_clear_error():
    x, f = mesh("catenoid")
    with pytest.raises(PartError, match="bay"):
        fabricate(x, f, FabParams(bay=(50.0, 50.0)))


def test_fabrication_is_deterministic():
    x, f = mesh("four")
    a, b = fabricate(x, f), fabricate(x.copy(), f.copy())
    assert [p.id for p in a.parts] == [p.id for p in b.parts]
    for p, q in zip(a.parts, b.parts):
        assert np.array_equal(p.outline, q.outline) and np.array_equal(p.holes, q.holes)
        assert len(p.engraving) == len(q.engraving)
    assert a.counts == b.counts


def test_occa_counts_and_invariants():
    if not hasattr(topologies, "occa"):
        pytest.skip("topologies.occa not available yet")
    m = subdivision.refine_strips(topologies.occa()).mesh
    fab = fabricate(m.vertices, m.faces)
    c = fab.counts
    assert (c["strips.inner_closed"], c["strips.outer_open"], c["rivets.crossing"]) == (84, 112, 1344)
    assert c["strips.inner"] == 84 and c["strips.outer"] == 112
    assert c["closure_tabs"] == 84
    for part, unf in zip(fab.parts, fab.unfolds):
        assert shapely.Polygon(part.outline).is_valid
        l2, l3 = edge_lengths(unf.triangles2d), edge_lengths(unf.triangles3d)
        assert np.all(np.abs(l2 - l3) <= 1e-6 * l3)
        p3 = unf.to_3d(part.holes)
        d = p3 - fab.rivets.centres[part.hole_rivets]
        ax = fab.rivets.axes[part.hole_rivets]
        perp = d - np.einsum("ij,ij->i", d, ax)[:, None] * ax
        assert np.linalg.norm(perp, axis=1).max() < 0.05
