"""Raster first-fit pass: exact spacing kept, rotation rules kept, and its quick rejection sound."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from occa_build.fabrication import nest_raster, nesting
from occa_build.fabrication.nesting import NestResult, SheetSpec, nest
from synthparts import bent_strips, occa_like, small_set, strip_part
from test_nesting import check_layout


def raster_result(parts, spec: SheetSpec, budget: int | None = None) -> NestResult:
    """The raster pass alone, per colour, as a NestResult; with ``budget``, each colour gets the share
    of it that ``nest`` gives (so the same score rules), else every rule."""
    layouts = []
    for colour in sorted({p.colour for p in parts}):
        group = [p for p in parts if p.colour == colour]
        u_axis = 1 if spec.height >= spec.width else 0
        items, bad = nesting._prepare(group, spec, u_axis)
        assert not bad
        share = 10 ** 9 if budget is None else max(1, int(budget * len(group) / len(parts)))
        slots, _ = nesting._raster(items, spec, u_axis, share)
        assert slots is not None
        layouts += nesting.sheet_layouts(slots, items, colour, spec, len(layouts))
    return NestResult(tuple(layouts), (), 0)


def test_raster_layout_keeps_spacing_margin_and_every_part():
    parts = occa_like(seed=4, n_inner=20, n_outer=24)
    spec = SheetSpec(rotation="free", spacing=5.0, kerf=0.3, margin=12.0)
    result = raster_result(parts, spec)
    check_layout(parts, result, spec)
    assert len({round(pl.rotation, 3) for pl in result.placements}) > 2  # it does turn parts


def test_raster_on_a_landscape_sheet():
    parts = bent_strips(8)
    spec = SheetSpec(width=1600, height=1000, rotation="steps", rotation_step=45.0, spacing=5.0)
    check_layout(parts, raster_result(parts, spec), spec)


@pytest.mark.parametrize("rotation,step", [("steps", 30.0), ("locked", 15.0)])
def test_raster_keeps_the_rotation_rules(rotation, step):
    parts = small_set(seed=5, n=10)
    spec = SheetSpec(rotation=rotation, rotation_step=step, spacing=4.0)
    result = raster_result(parts, spec)
    check_layout(parts, result, spec)
    rots = np.array([pl.rotation for pl in result.placements])
    grid = 180.0 if rotation == "locked" else step
    assert np.allclose(np.round(rots / grid) * grid, rots, atol=1e-6)


def test_coarse_mask_is_the_erosion_by_definition():
    rng = np.random.default_rng(1)
    for _ in range(60):
        m = (rng.random(tuple(rng.integers(3, 30, 2))) < 0.85).astype(np.uint8)
        for f in (2, 3, 4):
            mh, mw = m.shape
            ch, cw = -(-(mh + f) // f), -(-(mw + f) // f)
            want = np.ones((ch, cw), np.uint8)
            for a in range(f):
                for b in range(f):
                    shifted = np.zeros((ch * f, cw * f), np.uint8)
                    shifted[a:a + mh, b:b + mw] = m
                    want &= shifted.reshape(ch, f, cw, f).min(axis=(1, 3))
            assert np.array_equal(nest_raster._pool_mask(m, f), want)


def test_coarse_rejection_never_drops_a_free_position():
    """Every offset free on the fine grid (checked by direct correlation) is free on the coarse grid."""
    rng = np.random.default_rng(7)
    f = nest_raster.COARSE
    for _ in range(40):
        occ = (rng.random((40, 36)) < rng.uniform(0.05, 0.5)).astype(np.uint8)
        mask = (rng.random(tuple(rng.integers(2, 9, 2))) < 0.8).astype(np.uint8)
        fine = scipy.signal.correlate(occ.astype(float), mask.astype(float), mode="valid") < 0.5
        cshape = (occ.shape[0] // f + 3, occ.shape[1] // f + 3)
        coarse_occ = nest_raster._pool_occupied(occ, f, cshape).astype(float)
        cm = nest_raster._pool_mask(mask, f).astype(float)
        padded = np.zeros((cshape[0] + cm.shape[0], cshape[1] + cm.shape[1]))
        padded[:cshape[0], :cshape[1]] = coarse_occ
        coarse = scipy.signal.correlate(padded, cm, mode="valid") < 0.5
        jj, ii = np.nonzero(fine)
        assert coarse[jj // f, ii // f].all()


@pytest.mark.parametrize("make", [lambda: bent_strips(12), lambda: occa_like(seed=6, n_inner=12, n_outer=20)])
def test_nest_keeps_the_better_of_raster_and_skyline(monkeypatch, make):
    """Bent strips are a set where the raster pass beats plain skyline passes (it drops arms into
    bends); on Occa-like bands the skyline is at least as good. The nester never does worse than
    either on its own."""
    parts = make()
    spec = SheetSpec(rotation="free", spacing=5.0, time_budget=3.0)
    both = nest(parts, spec)
    check_layout(parts, both, spec)
    raster = raster_result(parts, spec, int(spec.time_budget * nesting.EVALUATIONS_PER_SECOND))
    monkeypatch.setattr(nesting, "KIT_SHARE", 0.0)
    skyline = nest(parts, spec)
    assert len(both.sheets) <= min(len(skyline.sheets), len(raster.sheets))
    if parts[0].id.startswith("V-"):
        assert len(raster.sheets) < len(skyline.sheets)


def test_small_budget_skips_the_raster_pass():
    parts = occa_like(seed=6, n_inner=12, n_outer=30)
    items, _ = nesting._prepare([p for p in parts if p.colour == "outer"], SheetSpec(rotation="free"), 1)
    assert nesting._raster(items, SheetSpec(rotation="free"), 1, 100) == (None, 0)
    slots, spent = nesting._raster(items, SheetSpec(rotation="free"), 1, 10 ** 9)
    assert slots is not None and spent > 0


def test_part_that_fits_only_diagonally_leaves_the_raster_pass_out():
    parts = [strip_part("W-01", "outer", 1750, 40), strip_part("W-02", "outer", 600, 40)]
    spec = SheetSpec(rotation="free")
    items, _ = nesting._prepare(parts, spec, 1)
    assert nesting._raster(items, spec, 1, 10 ** 9)[0] is None
    result = nest(parts, spec, max_evaluations=10 ** 6)
    assert not result.unplaced
    check_layout(parts, result, spec)


def test_painted_cells_cover_every_cell_a_shape_touches():
    """The raster's premise, against shapely: after the ``touch`` dilation, every grid cell that the
    shape intersects is marked (so no shared cell means no overlap)."""
    from shapely import Polygon, box

    rng = np.random.default_rng(3)
    grid = nest_raster.RasterGrid.make(300, 200, 10, 5, 5.0, 1)
    o = np.asarray(grid.origin)
    checked = 0
    for _ in range(120):
        n = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(1, 30, n)
        ring = rng.uniform(20, 150, 2) + np.c_[rad * np.cos(ang), rad * np.sin(ang)]
        shape = Polygon(ring)
        if not shape.is_valid:
            continue
        out = np.zeros(grid.shape, np.uint8)
        grid.paint(nest_raster._ring(ring, grid.touch), out, o)
        x0, y0, x1, y1 = shape.bounds
        for j in range(int((y0 - o[1]) // grid.cell), int((y1 - o[1]) // grid.cell) + 1):
            for i in range(int((x0 - o[0]) // grid.cell), int((x1 - o[0]) // grid.cell) + 1):
                cell = box(*(o + grid.cell * np.array([i, j])), *(o + grid.cell * np.array([i + 1, j + 1])))
                if shape.intersects(cell):
                    checked += 1
                    assert out[j, i], (ring.tolist(), i, j)
    assert checked > 1000


def test_progress_follows_the_raster_pass_and_never_goes_back():
    seen = []
    nest(bent_strips(12), SheetSpec(rotation="free", time_budget=1.0), progress=lambda f, msg: seen.append((f, msg)))
    fracs = [f for f, _ in seen]
    assert any(m == "outer: raster pass, 1 sheet filled" for _, m in seen), seen[:3]
    assert fracs[-1] == 1.0 and all(b >= a - 1e-12 for a, b in zip(fracs, fracs[1:]))


def _c_and_square():
    """A closed C almost as big as the usable sheet, its mouth 100 mm wide, and a 300 mm square that
    fits only inside it."""
    from occa_build.fabrication.parts import Part

    u = np.array([[0, 0], [1500, 0], [1500, 900], [800, 900], [800, 800], [1400, 800], [1400, 100], [100, 100],
                  [100, 800], [700, 800], [700, 900], [0, 900]], float)
    sq = np.array([[0, 0], [300, 0], [300, 300], [0, 300]], float)
    none = np.zeros((0, 2))
    return [Part("C-1", "outer", u, none, np.zeros(0), np.zeros(0, int)),
            Part("S-1", "outer", sq + 2000.0, none, np.zeros(0), np.zeros(0, int))]


def test_pocket_filling_puts_a_part_inside_another_that_the_skyline_cannot_reach():
    """The skyline reaches into a bend only from above, never through a narrow mouth; the pocket
    filling puts the square inside the C."""
    parts = _c_and_square()
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, _ = nesting._prepare(parts, spec, 1)
    plain, _ = nesting._pack(items, [0, 1], spec, 1, 1.0)
    kit = nesting._RasterKit.make(items, spec, 1)
    filled, spent = nesting._pack(items, [0, 1], spec, 1, 1.0, kit=kit)
    assert len(plain) == 2 and len(filled) == 1
    assert sorted(i for s in filled for i, _, _ in s) == [0, 1]
    assert nesting._spaced(items, filled, spec) and spent > 0
    result = NestResult(tuple(nesting.sheet_layouts(filled, items, "outer", spec)), (), 0)
    check_layout(parts, result, spec)
    with pytest.raises(nest_raster.OutOfBudget) as stop:
        nesting._pack(items, [0, 1], spec, 1, 1.0, kit=kit, cap=spent - 1)
    assert spent - 1 < stop.value.spent <= spent  # it stops at the first search past its cap


def test_emptiest_sheets_are_repacked_into_fewer_within_the_cap():
    """Eight short strips, each alone on a sheet: repacking the emptiest sheets together merges them,
    keeps every part once and the spacing, and stops at the first search past its cap."""
    parts = [strip_part(f"W-{k:02d}", "outer", 500 + 40 * k, 60) for k in range(8)]
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, _ = nesting._prepare(parts, spec, 1)
    alone = [nesting._pack(items, [i], spec, 1, 1.0)[0][0] for i in range(len(items))]
    kit = nesting._RasterKit.make(items, spec, 1)
    variants = [(list(range(len(items))), 1.0)]
    merged, spent = nesting._repack_tail(items, alone, spec, 1, kit, variants, 10 ** 9)
    assert len(merged) == 1
    assert sorted(i for s in merged for i, _, _ in s) == list(range(len(items)))
    assert nesting._spaced(items, merged, spec)
    for cap in (0, spent // 3):
        some, used = nesting._repack_tail(items, alone, spec, 1, kit, variants, cap)
        assert cap < used < spent and len(some) >= len(merged)
        assert sorted(i for s in some for i, _, _ in s) == list(range(len(items)))


def test_raster_pass_is_given_up_only_when_it_cannot_beat_the_bound():
    """At the mean fill of its first sheets, a pass that needs about n sheets is given up against a
    bound well below n and completes against a bound above it."""
    parts = occa_like(seed=6, n_inner=0, n_outer=90)
    spec = SheetSpec(rotation="free")
    items, _ = nesting._prepare(parts, spec, 1)
    kit = nesting._RasterKit.make(items, spec, 1)
    order = sorted(range(len(items)), key=lambda i: -items[i].area)
    full, spent = kit.first_fit(order, nest_raster.SCORES[:1])
    assert full is not None and len(full) > nesting.RASTER_PROBE
    quit_, used = kit.first_fit(order, nest_raster.SCORES[:1], bound=nesting.RASTER_PROBE - 1)
    assert quit_ is None and used < spent
    kept, _ = kit.first_fit(order, nest_raster.SCORES[:1], bound=2 * len(full))
    assert kept is not None and [[i for i, _, _ in s] for s in kept] == [[i for i, _, _ in s] for s in full]


def _outer_kit(parts, spec):
    items, _ = nesting._prepare([p for p in parts if p.colour == "outer"], spec, 1)
    kit = nesting._RasterKit.make(items, spec, 1)
    order = sorted(range(len(items)), key=lambda i: -items[i].area)
    return items, kit, order


def test_a_search_counts_the_correlations_it_makes_and_the_positions_it_scores(monkeypatch):
    """``RasterSheet.work``, which the budget charges, against counts of the work itself: the masks
    correlated on the coarse and on the fine grid, the free positions those give, and the occupancy
    spectra (two transforms of a 2-D grid each)."""
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, kit, order = _outer_kit(bent_strips(10), spec)
    seen = {"searches": 0, "coarse masks": 0, "fine masks": 0, "free positions": 0, "spectra": 0}
    free, fitting, rfft2 = nest_raster.RasterSheet._free, nest_raster.RasterSheet.fitting, nest_raster.sf.rfft2

    def counted_free(sheet, masks, spectrum, size, limits):
        out = free(sheet, masks, spectrum, size, limits)
        coarse = tuple(size) == tuple(sheet.coarse_shape)
        seen["coarse masks" if coarse else "fine masks"] += len(masks)
        seen["free positions"] += 0 if coarse else sum(int(f.sum()) for f in out)
        return out

    def counted_fitting(sheet, shape):
        out = fitting(sheet, shape)
        seen["searches"] += bool(len(out))
        return out

    def counted_rfft2(x, *args, **kwargs):
        seen["spectra"] += 0.5 * (np.ndim(x) == 2)
        return rfft2(x, *args, **kwargs)

    monkeypatch.setattr(nest_raster.RasterSheet, "_free", counted_free)
    monkeypatch.setattr(nest_raster.RasterSheet, "fitting", counted_fitting)
    monkeypatch.setattr(nest_raster.sf, "rfft2", counted_rfft2)
    sheets, spent = nest_raster.first_fit(order, kit.shapes, kit.classes, [it.area for it in items], kit.outline_at,
                                          kit.grid, nest_raster.SCORES[:1], nesting.RASTER_COST)
    work = np.sum([s.work for s in sheets], axis=0)
    assert dict(zip(nest_raster.WORK, work.tolist())) == seen
    assert seen["fine masks"] > 0 and seen["free positions"] > seen["fine masks"]
    assert spent == pytest.approx(float(work @ np.asarray(nesting.RASTER_COST)))


def test_the_raster_pass_uses_the_rules_its_first_sheet_says_it_affords():
    """With ``afford``, a pass fills every sheet by as many rules as it says, judged on what the first
    sheet's fill by the first rule did; with none it stops there."""
    spec = SheetSpec(rotation="free")
    items, kit, order = _outer_kit(occa_like(seed=6, n_inner=0, n_outer=40), spec)
    two, spent_two = kit.first_fit(order, nest_raster.SCORES[:2])
    asked = []
    got, spent = kit.first_fit(order, nest_raster.SCORES, afford=lambda work: asked.append(work.copy()) or 2)
    assert [[i for i, _, _ in s] for s in got] == [[i for i, _, _ in s] for s in two] and spent == spent_two
    first = nest_raster.RasterSheet(kit.grid)
    nest_raster.fill(first, order, kit.shapes, kit.classes, kit.outline_at, nest_raster.SCORES[0])
    assert len(asked) == 1 and np.array_equal(asked[0], first.work)
    none, spent_none = kit.first_fit(order, nest_raster.SCORES, afford=lambda work: 0)
    assert none is None and spent_none == pytest.approx(float(first.work @ np.asarray(nesting.RASTER_COST)))
