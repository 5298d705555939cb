"""Nesting invariants: inside the sheet, spacing kept, never mirrored, colours apart, deterministic."""

from __future__ import annotations

import numpy as np
import pytest
from shapely import Polygon, STRtree

from occa_build.errors import UserError
from occa_build.fabrication.nesting import NestingError, SheetSpec, nest, placed_parts
from synthparts import occa_like, small_set, strip_part


def signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def check_layout(parts, result, spec: SheetSpec, tol: float = 1e-6) -> None:
    """Independent geometric checks of a nest result."""
    by_id = {p.id: p for p in parts}
    placed_ids = [pl.part_id for pl in result.placements]
    unplaced = [u.part_id for u in result.unplaced]
    assert sorted(placed_ids + unplaced) == sorted(by_id)
    for sheet, moved in placed_parts(parts, result).items():
        colours = {p.colour for p in moved}
        assert colours == {result.sheets[sheet].colour}
        polys = []
        for p in moved:
            orig = by_id[p.id]
            assert signed_area(p.outline) == pytest.approx(signed_area(orig.outline), rel=1e-9)
            assert signed_area(p.outline) > 0
            x0, y0, x1, y1 = Polygon(p.outline).bounds
            m = spec.margin
            assert x0 >= m - tol and y0 >= m - tol and x1 <= spec.width - m + tol and y1 <= spec.height - m + tol
            polys.append(Polygon(p.outline))
        tree = STRtree(polys)
        a, b = tree.query(polys, predicate="dwithin", distance=spec.gap - 1e-3)
        pairs = {(i, j) for i, j in zip(a, b) if i < j}
        assert not pairs, f"parts closer than {spec.gap} mm on sheet {sheet}: {pairs}"
        area = sum(pl.area for pl in polys)
        assert result.sheets[sheet].utilisation == pytest.approx(area / (spec.width * spec.height), rel=1e-6)


def test_small_set_nests_validly():
    parts = small_set()
    spec = SheetSpec(spacing=5.0, kerf=0.2)
    result = nest(parts, spec, max_evaluations=3000)
    assert not result.unplaced
    check_layout(parts, result, spec)
    assert [s.colour for s in result.sheets] == sorted([s.colour for s in result.sheets], key=lambda c: c != "inner")


@pytest.mark.parametrize("rotation,step", [("free", 15.0), ("steps", 30.0), ("locked", 15.0)])
def test_rotation_modes(rotation, step):
    parts = small_set(seed=5, n=10)
    spec = SheetSpec(rotation=rotation, rotation_step=step, spacing=4.0)
    result = nest(parts, spec, max_evaluations=2000)
    check_layout(parts, result, spec)
    rots = np.array([pl.rotation for pl in result.placements])
    if rotation == "locked":
        assert np.all(np.isclose(rots, 0.0) | np.isclose(rots, 180.0))
    elif rotation == "steps":
        assert np.allclose(np.round(rots / step) * step, rots)


def test_nesting_is_deterministic():
    parts = occa_like(seed=3, n_inner=10, n_outer=14)
    spec = SheetSpec(rotation="free", time_budget=1.0)
    a = nest(parts, spec)
    b = nest(list(parts), spec)
    assert a.placements == b.placements
    assert a.evaluations == b.evaluations


def test_multi_sheet_spacing_and_margin_on_many_parts():
    parts = occa_like(seed=4, n_inner=24, n_outer=30)
    spec = SheetSpec(rotation="free", spacing=5.0, margin=12.0, time_budget=1.0)
    result = nest(parts, spec)
    assert not result.unplaced
    assert sum(s.colour == "inner" for s in result.sheets) >= 2
    check_layout(parts, result, spec)
    total = sum(abs(signed_area(p.outline)) for p in parts)
    assert result.utilisation == pytest.approx(total / (len(result.sheets) * spec.width * spec.height), rel=1e-6)


def test_true_shape_beats_bounding_boxes_for_curved_strips():
    parts = [strip_part(f"W-{i:02d}", "outer", 1200, 40, radius=1500) for i in range(12)]
    spec = SheetSpec(rotation="free", spacing=3.0, time_budget=0.5)
    result = nest(parts, spec)
    check_layout(parts, result, spec)
    assert len(result.sheets) == 1  # twelve nested arcs; their boxes (1200 x ~160) would need two sheets


def test_too_long_part_is_reported_not_placed():
    parts = [strip_part("W-01", "outer", 2500, 60), strip_part("W-02", "outer", 600, 60)]
    result = nest(parts, SheetSpec(), max_evaluations=500)
    assert [u.part_id for u in result.unplaced] == ["W-01"]
    assert "does not fit" in result.unplaced[0].reason
    assert [pl.part_id for pl in result.placements] == ["W-02"]


def test_diagonal_fit_when_allowed():
    part = strip_part("W-01", "outer", 1750, 40)
    free = nest([part], SheetSpec(rotation="free"), max_evaluations=200)
    assert not free.unplaced
    check_layout([part], free, SheetSpec(rotation="free"))
    locked = nest([part], SheetSpec(rotation="locked"), max_evaluations=200)
    assert [u.part_id for u in locked.unplaced] == ["W-01"]  # 1750 mm along x on a 1000 mm wide sheet


def test_progress_callback_and_budget():
    seen = []
    parts = small_set(seed=7, n=8)
    nest(parts, SheetSpec(), progress=lambda f, msg: seen.append((f, msg)), max_evaluations=400)
    fracs = [f for f, _ in seen]
    assert fracs and fracs[-1] == 1.0 and all(0.0 <= f <= 1.0 for f in fracs)
    assert all(b >= a - 1e-12 for a, b in zip(fracs, fracs[1:]))


def test_bad_settings_are_user_errors():
    with pytest.raises(NestingError, match="margin"):
        nest(small_set(n=2), SheetSpec(width=100, height=100, margin=60))
    dup = small_set(n=2)
    with pytest.raises(UserError, match="more than once"):
        nest([dup[0], dup[0]], SheetSpec())



TURNS = [0.0, 60.0, 17.0, 180.0, 33.3, 290.5]


def _copies(parts, k: int, mirror: bool = False, scale: float = 0.0):
    """k copies of every part, copy c turned by TURNS[c] and moved (optionally mirrored, or scaled
    by 1 + c * scale so that they are no longer congruent)."""
    from dataclasses import replace

    from occa_build.fabrication.nest_geometry import transform

    out = []
    for c in range(k):
        for n, p in enumerate(parts):
            outline = transform(p.outline * (1.0 + c * scale), TURNS[c % len(TURNS)], (37.0 * c, -11.0 * n))
            if mirror and c % 2:
                outline = outline[::-1] * [-1.0, 1.0]
            out.append(replace(p, id=f"{p.id}~{c}", outline=outline, holes=np.zeros((0, 2)),
                               hole_diameter=np.zeros(0), hole_rivets=np.zeros(0, np.int64), engraving=()))
    return out


def test_congruent_copies_share_their_search_and_nest_validly():
    base = small_set(seed=3, n=12)
    spec = SheetSpec(spacing=5.0)
    parts = _copies(base, 24)
    many = nest(parts, spec, max_evaluations=1)  # one greedy pass per colour
    check_layout(parts, many, spec)
    assert not many.unplaced
    half = nest(_copies(base, 12), spec, max_evaluations=1)
    assert many.evaluations < 2.5 * half.evaluations  # about linear in the copies
    # the same copies made 0.01 % larger each are no longer congruent and are all searched
    assert nest(_copies(base, 24, scale=1e-4), spec, max_evaluations=1).evaluations > 1.3 * many.evaluations


@pytest.mark.parametrize("rotation,step", [("steps", 30.0), ("locked", 15.0)])
def test_copies_keep_the_rotation_grid(rotation, step):
    parts = _copies(small_set(seed=7, n=8), 4)
    spec = SheetSpec(rotation=rotation, rotation_step=step, spacing=4.0)
    result = nest(parts, spec, max_evaluations=4000)
    check_layout(parts, result, spec)
    grid = step if rotation == "steps" else 180.0
    # copies turned by 60 and 180 degrees share the base part's search, the one turned by 17 does
    # not; every part still turns by whole steps from its own frame
    turns = np.array([pl.rotation for pl in result.placements]) / grid
    assert np.abs(turns - np.round(turns)).max() < 1e-6


def test_mirror_images_are_not_congruent():
    parts = _copies(small_set(seed=11, n=10), 4, mirror=True)
    spec = SheetSpec(spacing=5.0)
    check_layout(parts, nest(parts, spec, max_evaluations=3000), spec)


def _brute_spot(sheet, prof):
    """Every column's exact offset and score, as the skyline defines them, and the first best."""
    nb = len(prof.low)
    floor = sheet.v_floor + sheet.gap_pad - prof.v_low
    best = None
    for k in range(sheet.columns - nb + 1):
        u_lo = sheet.u_origin + k * sheet.dx + prof.u_raw_lo
        u_hi = sheet.u_origin + k * sheet.dx + prof.u_raw_hi
        if u_lo < sheet.u_min - 1e-6 or u_hi > sheet.u_max + 1e-6:
            continue
        win = sheet.sky[k:k + nb]
        voff = max(float(np.max(win - prof.low)), floor)
        if voff + prof.v_high > sheet.v_limit + 1e-9:
            continue
        score = win.mean() + sheet.gap_weight * (voff + prof.low.mean() - win.mean())
        if best is None or score < best[0] - 1e-9:
            best = (score, k, voff)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_skyline_search_finds_the_full_scans_best_column(seed):
    """The bounded search (block lower bounds, exact offsets in bound order) returns the same column
    and offset as scoring every column, on rugged skylines and profiles of every width class."""
    from occa_build.fabrication.nest_geometry import Profile
    from occa_build.fabrication.nest_skyline import BATCH, SkylineSheet

    rng = np.random.default_rng(seed)
    sheet = SkylineSheet(700, 1.0, 0.0, 0.0, 900.0, 1, u_min=5.0, u_max=690.0, gap_pad=2.0)
    sheet.sky[:] = np.cumsum(rng.normal(0, 6, 700)).clip(-100, None) + 300 + 200 * (seed % 2)
    for nb in (17, 64, 100, 333, 650):
        low = np.cumsum(rng.normal(0, 3, nb))
        high = low + rng.uniform(5, 60, nb)
        prof = Profile(0.0, 0.0, low, high, float(low.min()), float(high.max()), float(nb),
                       float(high.max() - low.min()), 0.5, nb - 0.5)
        lower = sheet._lower(prof, 0, sheet.columns - nb, -np.inf)
        exact = np.array([np.max(sheet.sky[k:k + nb] - low) for k in range(sheet.columns - nb + 1)])
        assert np.all(lower <= exact + 1e-9), "the block bound must never exceed the exact offset"
        csum = np.concatenate([[0.0], np.cumsum(sheet.sky)])
        before = sheet.work.copy()
        spot = sheet._best_spot(csum, prof, nb, sheet.columns - nb + 1)
        searches, batches, cells = (sheet.work - before)[[1, 2, 4]]
        assert searches == 1 and cells % nb == 0 and batches <= cells / nb <= BATCH * batches
        assert cells <= (sheet.columns - nb + 1) * nb  # what the budget is charged: the exact offsets computed
        brute = _brute_spot(sheet, prof)
        if brute is None:
            assert spot is None
        else:
            assert spot is not None and spot.column == brute[1]
            assert spot.v_offset == pytest.approx(brute[2], abs=1e-9)
            assert spot.score == pytest.approx(brute[0], abs=1e-6)


@pytest.mark.parametrize("factor", [1.5, 2.5, 4.0])
def test_budget_is_not_overrun_by_a_pass_it_cannot_afford(factor):
    """A skyline pass starts only if the colour's budget share still holds one of the average cost
    so far, so a colour spends at most its share, or the one pass it always gets."""
    from occa_build.fabrication.nesting import colour_budget, nest_colour

    parts, spec = occa_like(), SheetSpec()
    first = nest_colour(parts, spec, "outer", max_evaluations=1).evaluations
    total = int(factor * first * len(parts) / sum(p.colour == "outer" for p in parts))
    share = colour_budget(parts, spec, "outer", total)
    assert share >= first
    result = nest_colour(parts, spec, "outer", max_evaluations=total)
    assert first <= result.evaluations <= share
