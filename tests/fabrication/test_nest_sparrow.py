"""Sparrow compaction: sheets emptied by laying out others afresh, within the rules and the cap."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from occa_build.fabrication import nest_sparrow, nesting
from occa_build.fabrication.nest_geometry import transform
from occa_build.fabrication.nesting import NestResult, SheetSpec, nest
from occa_build.fabrication.parts import Part
from synthparts import strip_part
from test_nest_raster import _c_and_square
from test_nesting import check_layout


def _lone_strips():
    """Five short strips, two of them congruent copies of the first turned by 90 and 180 degrees."""
    parts = [strip_part(f"W-{k:02d}", "outer", 420 + 60 * k, 70, radius=900.0) for k in range(3)]
    for k, turn in enumerate((90.0, 180.0)):
        parts.append(replace(parts[0], id=f"W-0{k}c", outline=transform(parts[0].outline, turn, (300.0 * k, 50.0)),
                             holes=np.zeros((0, 2)), hole_diameter=np.zeros(0), hole_rivets=np.zeros(0, np.int64),
                             engraving=()))
    return parts


def _elim(items, sheets, spec, u_axis, cap, kit=None):
    """The elimination's sheets and the evaluations it spent, with a joiner of that cap."""
    joiner = nesting._Joiner(items, spec, u_axis, cap, kit)
    return nesting._eliminate(items, sheets, joiner), joiner.spent


def _alone(items, spec, u_axis):
    return [nesting._pack(items, [i], spec, u_axis, 1.0)[0][0] for i in range(len(items))]


@pytest.mark.parametrize("width,height,rotation,step", [(1000, 1600, "free", 15.0), (1000, 1600, "steps", 90.0),
                                                        (1600, 1000, "locked", 15.0)])
def test_lone_parts_are_gathered_on_one_sheet_within_the_rules(width, height, rotation, step):
    parts = _lone_strips()
    spec = SheetSpec(width=width, height=height, rotation=rotation, rotation_step=step, spacing=5.0, kerf=0.2)
    u_axis = 1 if height >= width else 0
    items, bad = nesting._prepare(parts, spec, u_axis)
    classes = len({it.cls for it in items})
    assert not bad and classes == (4 if rotation == "locked" else 3)  # copies on the grid share a class
    merged, spent = _elim(items, _alone(items, spec, u_axis), spec, u_axis, 10 ** 9)
    assert len(merged) == 1 and spent > 0
    result = NestResult(tuple(nesting.sheet_layouts(merged, items, "outer", spec)), (), 0)
    check_layout(parts, result, spec)  # every part once, inside the margins, the spacing kept
    if rotation != "free":
        grid = 180.0 if rotation == "locked" else step
        turns = np.array([pl.rotation for pl in result.placements]) / grid
        assert np.abs(turns - np.round(turns)).max() < 1e-6


def test_elimination_never_spends_more_than_its_cap():
    parts = _lone_strips()
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, _ = nesting._prepare(parts, spec, 1)
    alone = _alone(items, spec, 1)
    merged, spent = _elim(items, alone, spec, 1, 10 ** 9)
    for cap in (0, spent // 2):
        some, used = _elim(items, alone, spec, 1, cap)
        assert used <= cap and len(merged) <= len(some) <= len(alone)
        assert sorted(i for s in some for i, _, _ in s) == list(range(len(items)))
        assert nesting._spaced(items, some, spec)


def test_a_part_that_fits_a_sheet_as_it_is_needs_no_sparrow(monkeypatch):
    """With the raster kit, parts that fit another sheet's free space go there first-fit: five short
    strips, one per sheet, end on one sheet without a single sparrow layout."""
    def no_sparrow(*args, **kwargs):
        raise AssertionError("sparrow was asked to lay out a sheet")

    parts = _lone_strips()
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, _ = nesting._prepare(parts, spec, 1)
    alone = _alone(items, spec, 1)
    kit = nesting._RasterKit.make(items, spec, 1)
    monkeypatch.setattr(nest_sparrow, "solve", no_sparrow)
    monkeypatch.setattr(nest_sparrow, "first_fit", no_sparrow)
    merged, spent = _elim(items, alone, spec, 1, 10 ** 9, kit=kit)
    assert len(merged) == 1 and 0 < spent < 2 * nesting.SPARROW_CALL  # an attempt holds two parts at least
    check_layout(parts, NestResult(tuple(nesting.sheet_layouts(merged, items, "outer", spec)), (), 0), spec)
    with pytest.raises(AssertionError, match="sparrow"):
        _elim(items, alone, spec, 1, 10 ** 9)


def test_compaction_puts_the_square_inside_the_c():
    """One greedy pass leaves the square on a sheet of its own (the skyline cannot reach into the C
    through its 100 mm mouth); with a compaction budget, sparrow lays the C's sheet out afresh with
    the square inside, and the result is the same on every run."""
    parts = _c_and_square()
    plain = nest(parts, SheetSpec(rotation="free", spacing=5.0), max_evaluations=1)
    assert len(plain.sheets) == 2
    spec = SheetSpec(rotation="free", spacing=5.0, compaction=3.0)
    once = nest(parts, spec, max_evaluations=1)
    assert len(once.sheets) == 1
    check_layout(parts, once, spec)
    assert once.evaluations <= plain.evaluations + 3.0 * nesting.EVALUATIONS_PER_SECOND
    assert nest(parts, spec, max_evaluations=1) == once


def _bar(pid: str, length: float) -> Part:
    outline = np.array([[0.0, 0.0], [length, 0.0], [length, 190.0], [0.0, 190.0]])
    return Part(id=pid, colour="outer", outline=outline, holes=np.zeros((0, 2)), hole_diameter=np.zeros(0),
                hole_rivets=np.zeros(0, np.int64))


def test_a_part_with_no_room_anywhere_takes_a_smaller_parts_place(monkeypatch):
    """Bars as wide as the sheet, so a sheet holds bars end to end, 10 mm apart, in 1000 mm: X holds
    480, J 300 + 300 + 180, K 680. The 480 bar fits neither J nor K, so X empties only if it takes
    the place of a 300 bar in J (980 mm), which joins K (990 mm). With X the only sheet to empty,
    this swap is the one way to two sheets."""
    monkeypatch.setattr(nesting, "ELIM_CANDIDATES", 1)
    parts = [_bar("X-480", 480), _bar("J-300a", 300), _bar("J-300b", 300), _bar("J-180", 180), _bar("K-680", 680)]
    spec = SheetSpec(width=1020, height=220, margin=10, spacing=10, rotation="locked")
    items, bad = nesting._prepare(parts, spec, 0)
    assert not bad
    index = {it.part.id: k for k, it in enumerate(items)}
    start = []
    for group in (["X-480"], ["J-300a", "J-300b", "J-180"], ["K-680"]):
        sheets, _ = nesting._pack(items, [index[g] for g in group], spec, 0, 1.0)
        assert len(sheets) == 1
        start += sheets
    merged, spent = _elim(items, start, spec, 0, 10 ** 9)
    assert len(merged) == 2 and spent > 0
    result = NestResult(tuple(nesting.sheet_layouts(merged, items, "outer", spec)), (), 0)
    check_layout(parts, result, spec)
    together = sorted(sorted(items[i].part.id[0] for i, _, _ in s) for s in merged)
    assert together == [["J", "J", "X"], ["J", "K"]]


def _bar_of(pid: str, length: float, width: float) -> Part:
    return replace(_bar(pid, length), outline=np.array([[0.0, 0.0], [length, 0.0], [length, width], [0.0, width]]))


def test_a_left_out_part_goes_where_sparrows_first_layout_fits(monkeypatch):
    """A part the recombination left out is offered to its homes by sparrow's first layout of each
    before any full attempt. On a 1000 x 200 mm usable sheet, the emptiest home holds a 560 x 95 mm
    bar: a 480 x 190 mm bar fits neither beside it (95 + 10 + 190 > 200) nor after it (560 + 10 +
    480 > 1000). The fuller home holds three 100 x 190 mm bars, which leave it 190 mm more than the
    480 needs. The part goes there, for two first layouts and no full attempt."""
    parts = [_bar_of("A-560", 560, 95), *(_bar(f"B-{k}", 100) for k in range(3)), _bar("X-480", 480)]
    spec = SheetSpec(width=1020, height=220, margin=10, spacing=10, rotation="locked")
    items, bad = nesting._prepare(parts, spec, 0)
    assert not bad
    index = {it.part.id: k for k, it in enumerate(items)}
    homes = [nesting._pack(items, [index[g] for g in group], spec, 0, 1.0)[0] for group in
             (["A-560"], ["B-0", "B-1", "B-2"])]
    assert all(len(h) == 1 for h in homes)
    homes = [h[0] for h in homes]
    fill = [sum(items[i].area for i, _, _ in h) for h in homes]
    assert fill[0] < fill[1]  # the emptiest first, as the recombination orders them

    full = []
    first_fit = nest_sparrow.first_fit

    def counted(*args, **kwargs):
        full.append(args[4] if len(args) > 4 else kwargs.get("evaluations", nest_sparrow.EVALUATIONS))
        return first_fit(*args, **kwargs)

    monkeypatch.setattr(nest_sparrow, "first_fit", counted)
    joiner = nesting._Joiner(items, spec, 0, 10 ** 9, None)
    home, laid = joiner.settle(homes, index["X-480"])
    assert home == 1 and not full
    assert joiner.rank(homes, index["X-480"]) == [1, 0]  # the elimination's order after a failed move
    assert joiner.spent == nesting.PROBE_CALL * (2 ** 2 + 4 ** 2)
    assert joiner.probes[(frozenset([index["A-560"]]), index["X-480"])][0] > 1.0  # A's first layout is too long
    result = NestResult(tuple(nesting.sheet_layouts([homes[0], laid], items, "outer", spec)), (), 0)
    check_layout(parts, result, spec)
    assert joiner.settle([homes[0]], index["X-480"]) is None and full == [nest_sparrow.EVALUATIONS]


def test_parts_nearly_as_wide_as_the_sheet_use_it_edge_to_edge():
    """Sparrow keeps its separation from the strip's walls as well as between parts; the sheet's
    margin is its only edge clearance, so a part 4 mm narrower than the usable width still fits
    (it once made sparrow fail to place it at all), and so do bars end to end up to the full
    usable length, but not 0.1 mm more."""
    bar = np.array([[0.0, 0.0], [300.0, 0.0], [300.0, 196.0], [0.0, 196.0]])
    strip, gap = (1000.0, 200.0), 10.0
    poses = nest_sparrow.lay_out([bar, bar, bar], [[0.0]] * 3, strip, gap)
    assert poses is not None
    placed = [transform(bar, a, t) for a, t in poses]
    lo, hi = np.min([p.min(axis=0) for p in placed], axis=0), np.max([p.max(axis=0) for p in placed], axis=0)
    assert lo.min() >= 0.0 and hi[0] <= strip[0] and hi[1] <= strip[1]
    spans = sorted((p[:, 0].min(), p[:, 0].max()) for p in placed)
    assert all(b[0] - a[1] >= gap for a, b in zip(spans, spans[1:]))
    long = np.array([[0.0, 0.0], [326.7, 0.0], [326.7, 196.0], [0.0, 196.0]])  # 3 x 326.7 + 2 x 10 = 1000.1
    assert nest_sparrow.lay_out([long] * 3, [[0.0]] * 3, strip, gap) is None


def test_compaction_tops_every_colour_up_to_one_whole_budget():
    """The colours run side by side, so compaction evens out their whole budgets: three inner bars
    and one outer take 3/4 and 1/4 of a 4 s time budget, and 8 s of compaction bring both to
    (4 + 8) / 2 = 6 s; with 1 s, the inner time share (3 s) is already above the level the outer
    one reaches (1 + 1 = 2 s), so the outer colour takes all of it."""
    parts = [replace(_bar(f"I-{k}", 100), colour="inner") for k in range(3)] + [_bar("O-0", 900)]
    eps = nesting.EVALUATIONS_PER_SECOND
    for compaction, inner, outer in ((8.0, 3.0, 5.0), (1.0, 0.0, 1.0)):
        spec = SheetSpec(time_budget=4.0, compaction=compaction)
        shares = {c: nesting.compaction_budget(parts, spec, c) for c in ("inner", "outer")}
        assert shares == pytest.approx({"inner": inner * eps, "outer": outer * eps}, abs=1)
    spec = SheetSpec(time_budget=4.0, compaction=8.0)
    assert nesting.compaction_budget(parts, spec, "inner", max_evaluations=8 * eps) == pytest.approx(2 * eps, abs=1)
    assert nesting.compaction_budget(parts, spec, "other") == 0
    assert nesting.compaction_budget(parts, SheetSpec(), "outer") == 0


def test_recombination_takes_the_layouts_that_hold_most_and_fits_the_rest_in():
    """Bars end to end, 10 mm apart, in 1000 mm: the sheets A+C, B+D and E as they stand, and the
    layouts A+B (990 mm) and C+D (490 mm) made earlier. Two of the five layouts hold all but some
    bars, which then find room on them: the only two sheets that hold all five are A+B and C+D+E
    (980 mm)."""
    parts = [_bar("A-490", 490), _bar("B-490", 490), _bar("C-300", 300), _bar("D-180", 180), _bar("E-480", 480)]
    spec = SheetSpec(width=1020, height=220, margin=10, spacing=10, rotation="locked")
    items, bad = nesting._prepare(parts, spec, 0)
    assert not bad
    index = {it.part.id[0]: k for k, it in enumerate(items)}

    def sheet(group: str) -> list:
        sheets, _ = nesting._pack(items, [index[g] for g in group], spec, 0, 1.0)
        assert len(sheets) == 1
        return sheets[0]

    start = [sheet("AC"), sheet("BD"), sheet("E")]
    patterns = nesting._Patterns(items)
    patterns.add(start + [sheet("AB"), sheet("CD")])
    kit = nesting._RasterKit.make(items, spec, 0)
    joiner = nesting._Joiner(items, spec, 0, 10 ** 9, kit, patterns)
    merged = nesting._recombine(items, start, patterns, joiner)
    assert len(merged) == 2 and joiner.spent > 0
    check_layout(parts, NestResult(tuple(nesting.sheet_layouts(merged, items, "outer", spec)), (), 0), spec)
    together = sorted("".join(sorted(items[i].part.id[0] for i, _, _ in s)) for s in merged)
    assert together == ["AB", "CDE"]
    again = nesting._Patterns(items)
    again.add(start + [sheet("AB"), sheet("CD")])
    twice = nesting._recombine(items, start, again, nesting._Joiner(items, spec, 0, 10 ** 9, kit, again))
    assert [[(i, r, tuple(off)) for i, r, off in s] for s in twice] == \
        [[(i, r, tuple(off)) for i, r, off in s] for s in merged]  # the same on every run
    for cap in (0, joiner.spent // 2):
        capped = nesting._Joiner(items, spec, 0, cap, kit, nesting._Patterns(items))
        capped.patterns.add(patterns.layouts.values())
        some = nesting._recombine(items, start, capped.patterns, capped)
        assert capped.spent <= cap and len(some) in (2, 3)
        assert sorted(i for s in some for i, _, _ in s) == list(range(len(items)))


def _ells():
    """Six L-shaped parts whose first greedy layout needs 1.05 strip lengths: sparrow fits them after
    some 50 reports and goes on shrinking for some 200 more."""
    sizes = [(238, 185, 50), (235, 148, 70), (340, 131, 60), (249, 138, 61), (233, 161, 58), (336, 93, 59)]
    shapes = [np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]], float) for a, b, t in sizes]
    return shapes, [[0.0, 90.0, 180.0, 270.0]] * len(shapes), (700.0, 300.0), 5.0


def test_first_fit_is_the_first_layout_a_whole_run_reports_within_the_strip():
    """The answer is read off the run's reports: the same run left to its end (its reports read here
    straight from spyrrow) reports that layout first among those within the strip, after as many
    reports; the layout is the same on the main thread, where the run is ended there, and on
    another thread, where it cannot be; and a strip too short for the parts gives no layout."""
    import concurrent.futures
    import spyrrow

    shapes, oris, strip, gap = _ells()
    queue = spyrrow.ProgressQueue()
    final = nest_sparrow._instance(shapes, oris, strip, gap).solve(nest_sparrow._config(gap, 20000), progress=queue)
    reports = queue.drain()
    within = strip[0] + 2 * gap
    k = next(k for k, (kind, s) in enumerate(reports)
             if kind in (spyrrow.ReportType.ExplFeas, spyrrow.ReportType.CmprFeas) and s.width <= within)
    assert reports[0][1].width > within and k + 1 < len(reports) and final.width < reports[k][1].width
    needed, poses, seen = nest_sparrow.first_fit(shapes, oris, strip, gap, 20000)
    assert seen == k + 1 and needed == pytest.approx((reports[k][1].width - 2 * gap) / strip[0])
    expected = {int(p.id): (p.rotation, np.array(p.translation) - gap) for p in reports[k][1].placed_items}
    for j, (angle, at) in enumerate(poses):
        assert angle == expected[j][0] and np.array_equal(at, expected[j][1])
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        elsewhere = pool.submit(nest_sparrow.first_fit, shapes, oris, strip, gap, 20000).result()
    assert elsewhere[2] == seen and all(a == b and np.array_equal(s, t) for (a, s), (b, t) in zip(elsewhere[1], poses))
    short = nest_sparrow.first_fit(shapes, oris, (0.5 * strip[0], strip[1]), gap, 2000)
    assert short[0] > 1.0 and short[1] is None and short[2] is None


def test_greedy_is_the_first_layout_a_whole_run_reports():
    """A probe is sparrow's greedy layout, before any search: the first report of the same run left
    to its end (read here straight from spyrrow), with the poses of that report when it fits,
    the same on another thread, where the run cannot be ended there; none when it is too long."""
    import concurrent.futures
    import spyrrow

    shapes, oris, strip, gap = _ells()
    queue = spyrrow.ProgressQueue()
    nest_sparrow._instance(shapes, oris, strip, gap).solve(nest_sparrow._config(gap, 20000), progress=queue)
    first = queue.drain()[0][1]
    needed, poses = nest_sparrow.greedy(shapes, oris, strip, gap)
    assert needed == pytest.approx((first.width - 2 * gap) / strip[0]) and needed > 1.0 and poses is None
    roomy = (1.2 * strip[0], strip[1])
    queue = spyrrow.ProgressQueue()
    nest_sparrow._instance(shapes, oris, roomy, gap).solve(nest_sparrow._config(gap, 2000), progress=queue)
    reports = queue.drain()
    assert len(reports) > 1 and reports[-1][1].width < reports[0][1].width  # the run goes on past its first
    needed, poses = nest_sparrow.greedy(shapes, oris, roomy, gap)
    assert needed == pytest.approx((reports[0][1].width - 2 * gap) / roomy[0]) and needed <= 1.0
    expected = {int(p.id): (p.rotation, np.array(p.translation) - gap) for p in reports[0][1].placed_items}
    assert all(angle == expected[j][0] and np.array_equal(at, expected[j][1]) for j, (angle, at) in enumerate(poses))
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        elsewhere = pool.submit(nest_sparrow.greedy, shapes, oris, roomy, gap).result()
    assert elsewhere[0] == needed and all(a == b and np.array_equal(s, t)
                                          for (a, s), (b, t) in zip(elsewhere[1], poses))


def test_a_watched_run_ends_when_its_watcher_says_so():
    """A run given 30 s (and no evaluation budget) ends within a few seconds of its watcher saying
    so, returns sparrow's layout, and leaves the stop signal's handler as it found it."""
    import signal
    import time

    import spyrrow

    shapes, oris, strip, gap = _ells()
    instance = nest_sparrow._instance(shapes * 4, oris * 4, strip, gap)
    config = spyrrow.StripPackingConfig(total_computation_time=30, early_termination=False, seed=1, num_workers=1,
                                        min_items_separation=gap)
    calls = []
    before = signal.getsignal(nest_sparrow.STOP_SIGNAL)
    start = time.monotonic()
    solution = nest_sparrow.run_watched(instance, config, spyrrow.ProgressQueue(), lambda: calls.append(0) or len(calls) > 50)
    assert time.monotonic() - start < 10.0 and len(calls) == 51
    assert len(solution.placed_items) == 24 and signal.getsignal(nest_sparrow.STOP_SIGNAL) is before


def test_an_attempt_that_fits_is_charged_for_the_work_up_to_its_first_fit(monkeypatch):
    """A full sparrow attempt costs SPARROW_CALL a part when it finds no layout; one that fits stops
    there and costs its first layout's share (PROBE_CALL a part squared) plus REPORT_CALL for each progress
    report up to the fit, never more than the full charge."""
    parts = _c_and_square()
    spec = SheetSpec(rotation="free", spacing=5.0)
    items, _ = nesting._prepare(parts, spec, 1)
    answers = []
    first_fit = nest_sparrow.first_fit

    def recorded(*args, **kwargs):
        answers.append(first_fit(*args, **kwargs))
        return answers[-1]

    monkeypatch.setattr(nest_sparrow, "first_fit", recorded)
    alone = _alone(items, spec, 1)
    joiner = nesting._Joiner(items, spec, 1, 10 ** 9, None)
    laid = joiner.relay(alone[0], 1)
    assert laid is not None and len(answers) == 1 and answers[0][2] is not None
    fitted = min(nesting.SPARROW_CALL * 2, nesting.PROBE_CALL * 2 ** 2 + nesting.REPORT_CALL * answers[0][2])
    assert joiner.spent == fitted < nesting.SPARROW_CALL * 2
    bars = [_bar("A-600", 600), _bar("B-600", 600)]  # 600 + 10 + 600 mm > 1000 mm: no layout holds both
    spec = SheetSpec(width=1020, height=220, margin=10, spacing=10, rotation="locked")
    items, _ = nesting._prepare(bars, spec, 0)
    joiner = nesting._Joiner(items, spec, 0, 10 ** 9, None)
    assert joiner.relay(_alone(items, spec, 0)[0], 1) is None
    assert len(answers) == 2 and answers[-1][2] is None and joiner.spent == nesting.SPARROW_CALL * 2


@pytest.mark.parametrize("watched", [False, True])
def test_ctrl_c_during_a_run_stops_it_and_is_raised_again(watched):
    """spyrrow ends a run on Ctrl-C and swallows the KeyboardInterrupt; a run of 30 s interrupted
    after 0.2 s raises it within a few seconds, with or without a watcher, so an interrupted run
    never passes for a finished one, and Python's own handler is back afterwards."""
    import _thread
    import signal
    import threading
    import time

    import spyrrow

    shapes, oris, strip, gap = _ells()
    instance = nest_sparrow._instance(shapes * 4, oris * 4, strip, gap)
    config = spyrrow.StripPackingConfig(total_computation_time=30, early_termination=False, seed=1, num_workers=1,
                                        min_items_separation=gap)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer = threading.Timer(0.2, _thread.interrupt_main)
        start = time.monotonic()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            if watched:
                nest_sparrow.run_watched(instance, config, spyrrow.ProgressQueue(), lambda: False)
            else:
                nest_sparrow.run_watched(instance, config)
        timer.join()
        assert time.monotonic() - start < 10.0
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
