"""One sheet's parts laid out afresh by sparrow (the ``spyrrow`` binding): strip packing with
overlap minimisation, which can slide and turn every part of a full sheet to make room for one
more, where our constructive passes only ever add parts to the free space.

The sheet is a strip as wide as its short usable side; the parts fit the sheet when the strip they
need is no longer than its long usable side. Sparrow keeps its separation from the strip's walls as
well as between parts, so the strip it is given is wider and longer by that much on each side (the
sheet's margin already keeps parts off its edge). A fixed seed, one worker and a budget of
evaluations (never of time) make every answer the same on every machine of one CPU architecture.

Sparrow goes on shrinking its strip long after the parts fit the sheet, and spyrrow cannot be told
where to stop. ``first_fit`` watches its progress reports from a thread and, at the first layout
within the sheet, ends the run the one way spyrrow offers: a signal, whose Python handler raises
inside spyrrow's check for signals. The answer is that first layout, read from the reports, so it
does not depend on when the run actually ended (nor on whether it could be ended early at all).
The same check makes spyrrow end a run on Ctrl-C and swallow the KeyboardInterrupt; every run
here raises it again once the run has ended, so an interrupted layout is never taken for an
answer (nor cached).
"""

from __future__ import annotations

import _thread
import signal
import threading
from typing import Callable, Sequence

import numpy as np

from occa_build.fabrication.nest_geometry import transform

SEED = 20230
EVALUATIONS = 50000  # sparrow's candidate placements per layout attempt (about 1 s on Occa's sheets)
PROBE_EVALUATIONS = 1  # the budget of a run for its greedy layout alone (ended at its first report where it can be)
TIME_LIMIT = 3600  # s; never reached at EVALUATIONS, so the evaluation budget alone ends a run
SEPARATION_EPS = 0.02  # mm added to the spacing: sparrow's coordinates are single precision
POLL = 0.002  # s between two looks at a run's progress reports
STOP_SIGNAL = getattr(signal, "SIGUSR1", None)  # its handler is ours only while a run is watched


def strip_orientations(outline: np.ndarray, candidates: Sequence[float], strip: tuple[float, float]) -> list[float]:
    """The candidate angles (degrees, strip frame) at which the part fits a strip of length
    ``strip[0]`` and width ``strip[1]``, rounded and without repeats."""
    keep = []
    for a in sorted({round(float(a) % 360.0, 6) for a in candidates}):
        q = transform(outline, a, (0.0, 0.0))
        ext = q.max(axis=0) - q.min(axis=0)
        if ext[0] <= strip[0] - 2 * SEPARATION_EPS and ext[1] <= strip[1] - 2 * SEPARATION_EPS:
            keep.append(a)
    return keep


Poses = list[tuple[float, np.ndarray]]


def _instance(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
              gap: float):
    import spyrrow

    items = [spyrrow.Item(str(k), [(float(x), float(y)) for x, y in outline], demand=1,
                          allowed_orientations=[float(a) for a in oris])
             for k, (outline, oris) in enumerate(zip(outlines, orientations))]
    return spyrrow.StripPackingInstance("sheet", float(strip[1]) + 2 * float(gap), items)


def _config(gap: float, evaluations: int):
    import spyrrow

    return spyrrow.StripPackingConfig(total_computation_time=TIME_LIMIT, min_items_separation=gap + SEPARATION_EPS,
                                      seed=SEED, num_workers=1, max_evaluations=evaluations)


def _answer(solution, n: int, strip: tuple[float, float], gap: float) -> tuple[float, Poses | None]:
    """The strip length a solution needs over the strip's, and its poses in the strip frame when it
    fits (sparrow's walls are ``gap`` outside the strip)."""
    wall = float(gap)  # sparrow keeps gap + SEPARATION_EPS from its walls: SEPARATION_EPS from the sheet's
    needed = (solution.width - 2 * wall) / strip[0]
    if solution.width > strip[0] + 2 * wall:
        return needed, None
    poses: list[tuple[float, np.ndarray] | None] = [None] * n
    for placed in solution.placed_items:
        poses[int(placed.id)] = (float(placed.rotation), np.array(placed.translation, float) - wall)
    if any(p is None for p in poses):
        return needed, None
    return needed, poses  # type: ignore[return-value]


def solve(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
          gap: float, evaluations: int = EVALUATIONS) -> tuple[float, Poses | None]:
    """The strip length sparrow needs for the outlines over the strip's length (inf if it finds no
    first placement for some part), and their poses (angle in degrees, then translation) inside the
    strip [0, strip[0]] x [0, strip[1]], at least ``gap`` apart, when that is at most 1. The caller
    checks the exact geometry."""
    solution = run_watched(_instance(outlines, orientations, strip, gap), _config(gap, evaluations))
    if solution is None:  # no first placement found for some part
        return float("inf"), None
    return _answer(solution, len(outlines), strip, gap)


class _Stop(Exception):
    """Raised by the stop signal's handler inside spyrrow's check for signals: ends the run there."""


def _raise_stop(signum, frame) -> None:
    raise _Stop


def _checkpoint() -> None:
    """A Python call: pending signal handlers run on entering it."""


def run_watched(instance, config, queue=None, found: Callable[[], bool] | None = None):
    """``instance.solve(config, progress=queue)``; with ``found``, another thread calls it every POLL
    seconds meanwhile and ends the run once it returns True. spyrrow ends a run on any signal whose
    Python handler raises, and swallows the exception, so a Ctrl-C during the run is noted and
    raised again once the run has ended: an interrupted run never passes for a finished one. Only
    the main thread gets signals; elsewhere a run always goes on to its end. Returns sparrow's
    solution, None when it found no first placement or when the stop came after the run's last
    check."""
    main = threading.current_thread() is threading.main_thread()
    interrupted: list[int] = []

    def on_interrupt(signum, frame) -> None:
        interrupted.append(signum)
        raise KeyboardInterrupt

    handlers = {}
    if main and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        handlers[signal.SIGINT] = on_interrupt
    stoppable = main and found is not None and STOP_SIGNAL is not None
    if stoppable:
        handlers[STOP_SIGNAL] = _raise_stop
    done = threading.Event()

    def watch() -> None:
        while not done.wait(POLL):
            if found():
                if stoppable:
                    _thread.interrupt_main(STOP_SIGNAL)
                return

    previous = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
    watcher = None
    if found is not None:
        watcher = threading.Thread(target=watch, name="sparrow-watch", daemon=True)
        watcher.start()
    solution = None
    try:
        try:
            solution = instance.solve(config) if queue is None else instance.solve(config, progress=queue)
        except (_Stop, RuntimeError):  # a stop after the run's last check; no first placement
            pass
        while watcher is not None:  # the watcher's one stop, if it sends it after the run, is handled here
            try:
                done.set()
                watcher.join()
                _checkpoint()
                break
            except _Stop:
                pass
    finally:  # a handler set outside Python reads as None and cannot be put back
        done.set()
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
    if interrupted:
        raise KeyboardInterrupt
    return solution


def _first_report(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
                  gap: float, evaluations: int, accept: Callable[[object, object], bool]):
    """A sparrow run ended at its first progress report that ``accept(kind, solution)`` takes:
    that solution, the number of reports up to it and None; else None, None and the run's final
    solution (None when it found no first placement). The answer is that of the run left to its
    end, wherever and whenever the run is actually ended."""
    import spyrrow

    queue = spyrrow.ProgressQueue()
    hit: list = []
    seen = [0]

    def scan() -> bool:
        for kind, solution in queue.drain():
            if hit:
                break
            seen[0] += 1
            if accept(kind, solution):
                hit.append(solution)
        return bool(hit)

    final = run_watched(_instance(outlines, orientations, strip, gap), _config(gap, evaluations), queue, scan)
    if hit or scan():
        return hit[0], seen[0], None
    return None, None, final


def first_fit(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
              gap: float, evaluations: int = EVALUATIONS) -> tuple[float, Poses | None, int | None]:
    """``solve`` stopped at the first layout sparrow reports within the strip: that layout, with the
    number of progress reports up to it (a measure of the work done, for the caller's budget; None
    when no layout fits and the run went to its end). The answer is that of the run left to its end
    with its first fitting report taken, wherever and whenever the run is actually ended."""
    import spyrrow

    target = float(strip[0]) + 2 * float(gap)
    feasible = (spyrrow.ReportType.ExplFeas, spyrrow.ReportType.CmprFeas)
    found, reports, final = _first_report(outlines, orientations, strip, gap, evaluations,
                                          lambda kind, solution: kind in feasible and solution.width <= target)
    if found is not None:
        return _answer(found, len(outlines), strip, gap) + (reports,)
    if final is None:
        return float("inf"), None, None
    return _answer(final, len(outlines), strip, gap) + (None,)


def greedy(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
           gap: float) -> tuple[float, Poses | None]:
    """Sparrow's first, greedy layout, before any search (its first progress report; the run is
    ended there): the strip length it needs over the strip's (inf if it finds no first placement
    for some part), and its poses when that is at most 1. Its time grows with the square of the
    parts (each is placed against all placed before it)."""
    found, _, _ = _first_report(outlines, orientations, strip, gap, PROBE_EVALUATIONS, lambda kind, solution: True)
    if found is None:
        return float("inf"), None
    return _answer(found, len(outlines), strip, gap)


def lay_out(outlines: Sequence[np.ndarray], orientations: Sequence[Sequence[float]], strip: tuple[float, float],
            gap: float, evaluations: int = EVALUATIONS) -> list[tuple[float, np.ndarray]] | None:
    """Poses (angle in degrees, then translation) that put every outline inside the strip
    [0, strip[0]] x [0, strip[1]] at least ``gap`` apart, or None if sparrow finds none."""
    return solve(outlines, orientations, strip, gap, evaluations)[1]
