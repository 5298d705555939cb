"""The task graph and the cache: hits, misses, early cutoff, minimal re-runs, crashes, corruption."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import toygraph
from occa_build.engine import artifact as art
from occa_build.engine.explain import explain
from occa_build.engine.executors import PoolExecutor
from occa_build.engine.graph import Graph, SpecView, Task, UndeclaredRead
from occa_build.engine.run import TaskFailed, build
from occa_build.engine.store import Store
from occa_build.spec import Project


def spec(**sections) -> Project:
    return Project.model_validate(sections)


def statuses(result) -> dict[str, str]:
    return {n: r.status for n, r in result.records.items()}


def ran(result) -> set[str]:
    return set(result.ran())


@pytest.fixture
def store(tmp_path: Path) -> Store:
    return Store(tmp_path / "cache")


def test_cold_build_runs_everything_then_all_hits(store):
    g = toygraph.graph()
    assert ran(build(g, spec(), store)) == set(g.order)
    again = build(g, spec(), store)
    assert ran(again) == set()
    assert set(statuses(again).values()) == {"cached"}


def test_sheet_change_reruns_only_readers_and_dependants(store):
    g = toygraph.graph()
    first = build(g, spec(), store)
    second = build(g, spec(sheet={"width": 1500}), store)
    expected = {"nest"} | g.dependants("nest")
    assert ran(second) == expected == {"nest", "cut"}
    for name in set(g.order) - expected:
        assert second.records[name].key == first.records[name].key


def test_early_cutoff_stops_at_identical_bytes(store):
    g = toygraph.graph()
    build(g, spec(topology={"separation": 150}), store)
    second = build(g, spec(topology={"separation": 160}), store)
    assert ran(second) == {"coarse"}  # 1.5 and 1.6 round to the same value: guide is not re-run
    third = build(g, spec(topology={"separation": 260}), store)
    assert ran(third) == {"coarse", "guide"}


def test_code_version_bump_reruns_task_and_changed_dependants(store):
    build(toygraph.graph(), spec(), store)
    result = build(toygraph.graph(version=2), spec(), store)
    assert ran(result) == {"nest"}  # same output bytes: cut is cut off


def test_explain_names_the_changed_field_and_version(store):
    scope = "s"
    build(toygraph.graph(), spec(), store, scope=scope)
    ex = {e.name: e for e in explain(toygraph.graph(version=3), spec(sheet={"width": 1500}), store, scope)}
    assert ex["geo"].status == "cached"
    assert "sheet.width 1000.0 -> 1500.0" in ex["nest"].reasons
    assert "code version 1 -> 3" in ex["nest"].reasons
    assert ex["cut"].reasons == ("upstream nest will re-run",)
    assert ex["guide"].status == "cached"


def test_explain_upstream_changed_when_upstream_already_rebuilt(store):
    build(toygraph.graph(), spec(), store, scope="s")
    g = toygraph.graph()
    build(g.upto(["geo"]), spec(topology={"radius": 99}), store)  # geo rebuilt, nothing else
    ex = {e.name: e for e in explain(g, spec(topology={"radius": 99}), store, "s")}
    assert ex["geo"].status == "cached"
    assert ex["nest"].reasons == ("upstream geo changed",)


def test_spec_view_rejects_undeclared_reads():
    view = SpecView(spec(), ["sheet.width", "topology"])
    assert view.sheet.width == 1000.0
    assert view.topology.radius == Project().topology.radius
    with pytest.raises(UndeclaredRead, match="sheet.height"):
        view.sheet.height
    with pytest.raises(UndeclaredRead, match="material"):
        view.material
    assert view.reads == {"sheet.width", "topology"}


def test_task_reading_undeclared_field_fails_the_build(store):
    g = Graph.of([Task("sneaky", toygraph.sneaky, 1, reads=("sheet.height",))])
    with pytest.raises(TaskFailed, match="sheet.width"):
        build(g, spec(), store)
    assert list(store.actions()) == []


def test_keys_ignore_undeclared_fields(store):
    g = toygraph.graph()
    a = build(g, spec(), store)
    b = build(g, spec(material={"name": "PETG"}, rivets={"diameter": 5}), store)
    assert ran(b) == set()
    assert [r.key for r in a.records.values()] == [r.key for r in b.records.values()]


def test_corrupted_blob_is_detected_and_rebuilt(store):
    g = toygraph.graph()
    first = build(g, spec(), store)
    blob = store._blob_path(first.records["nest"].output)
    blob.chmod(0o644)
    blob.write_bytes(blob.read_bytes()[:-1] + b"X")  # same size, wrong content
    warnings = []
    store.warn = warnings.append
    assert ran(build(g, spec(), store)) == set()  # nobody reads the blob: size check only
    second = build(g, spec(), store, read=["nest"])  # read back: re-hashed, rejected, rebuilt
    assert ran(second) == {"nest"}
    assert second.payloads["nest"] == store.get_blob(first.records["nest"].output)
    assert store.verify() == []
    assert any("does not match its digest" in w for w in warnings)
    assert list((store.root / "quarantine").iterdir())


def test_corrupted_upstream_read_by_a_worker_is_rebuilt(store):
    g = toygraph.graph()
    first = build(g, spec(), store)
    blob = store._blob_path(first.records["nest"].output)
    blob.chmod(0o644)
    blob.write_bytes(blob.read_bytes()[:-1] + b"X")
    entry = store._action_path(first.records["cut"].key)
    entry.unlink()  # cut must run and read nest's damaged bytes
    second = build(g, spec(), store)
    assert {"nest", "cut"} <= ran(second)
    assert second.records["cut"].output == first.records["cut"].output
    assert store.verify() == []


def test_corrupted_action_entry_is_quarantined_and_rebuilt(store):
    g = toygraph.graph()
    first = build(g, spec(), store)
    entry = store._action_path(first.records["geo"].key)
    entry.write_text("{not json")
    second = build(g, spec(), store)
    assert "geo" in ran(second)
    assert second.records["geo"].output == first.records["geo"].output
    assert store.verify() == []


def test_truncated_blob_is_a_miss(store):
    g = toygraph.graph()
    first = build(g, spec(), store)
    blob = store._blob_path(first.records["guide"].output)
    blob.chmod(0o644)
    blob.write_bytes(b"")
    assert store.verify() != []
    second = build(g, spec(), store)
    assert "guide" in ran(second)
    assert store.verify() == []


def test_verify_repair_quarantines(store):
    first = build(toygraph.graph(), spec(), store)
    blob = store._blob_path(first.records["geo"].output)
    blob.chmod(0o644)
    blob.write_bytes(b"garbage!")
    assert len(store.verify()) >= 1
    store.verify(repair=True)
    assert store.verify() == []


def test_failed_write_leaves_no_entry(store, monkeypatch):
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError):
        build(toygraph.graph(), spec(), store)
    monkeypatch.setattr(os, "replace", real)
    assert store.verify() == []
    assert list((store.root / "tmp").iterdir()) == []
    assert ran(build(toygraph.graph(), spec(), store))  # completes


def test_sigkill_mid_task_leaves_a_valid_cache(tmp_path):
    started = tmp_path / "started"
    script = (
        "import toygraph; from occa_build.engine.run import build; from occa_build.engine.store import Store;"
        "from occa_build.spec import Project;"
        f"build(toygraph.graph(with_slow=True), Project(), Store({str(tmp_path / 'cache')!r}))"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(toygraph.__file__).parent), "TOY_SLEEP": "60",
           "TOY_STARTED": str(started)}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.time() + 60
    while not started.exists() and time.time() < deadline:
        time.sleep(0.05)
    assert started.exists()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    store = Store(tmp_path / "cache")
    assert store.verify() == []
    os.environ.pop("TOY_SLEEP", None)
    result = build(toygraph.graph(with_slow=True), Project(), store)
    assert result.records["slow"].status == "ran"
    assert result.records["geo"].status == "cached"  # finished before the kill
    assert store.verify() == []


def test_process_pool_gives_the_same_outputs(tmp_path):
    serial = build(toygraph.graph(), spec(), Store(tmp_path / "a"))
    pool = PoolExecutor(2)
    try:
        parallel = build(toygraph.graph(), spec(), Store(tmp_path / "b"), executor=pool)
    finally:
        pool.close()
    assert {n: r.output for n, r in serial.records.items()} == {n: r.output for n, r in parallel.records.items()}
    assert ran(parallel) == set(toygraph.graph().order)


def _costly(costs: dict[str, float]) -> Graph:
    """The toy graph with the given costs."""
    import dataclasses

    return Graph.of(dataclasses.replace(t, cost=costs.get(t.name, t.cost)) for t in toygraph.graph())


def test_ranks_are_the_costliest_chain_from_each_task():
    g = _costly({"geo": 1.0, "coarse": 2.0, "nest": 4.0, "cut": 8.0, "guide": 0.5})
    assert g.ranks() == {"cut": 8.0, "nest": 12.0, "guide": 0.5, "geo": 13.0, "coarse": 2.5}


class _Recorder:
    """An executor with ``slots`` calls at a time, run when waited on; records what overlapped."""

    def __init__(self, slots: int) -> None:
        self.slots, self.waiting, self.started, self.most = slots, [], [], 0

    def submit(self, fn, *args):
        import concurrent.futures as cf

        fut = cf.Future()
        self.waiting.append((fut, fn, args))
        self.started.append(args[1].name)
        self.most = max(self.most, len(self.waiting))
        return fut

    def wait_any(self, futures):
        fut, fn, args = self.waiting.pop(0)
        fut.set_result(fn(*args))
        return [fut]

    def cancel(self, futures):
        pass


@pytest.mark.parametrize("slots", [1, 2])
def test_ready_tasks_start_longest_chain_first_within_the_slots(store, slots):
    """geo and coarse are ready at once: coarse (graph order) goes first only when it heads the
    costlier chain; never more calls outstanding than the executor's slots."""
    for costs, first in (({"coarse": 5.0}, "coarse"), ({"cut": 5.0}, "geo")):
        rec = _Recorder(slots)
        build(_costly(costs), spec(), Store(store.root / f"{first}{slots}"), rec)
        assert rec.started[0] == first and rec.most <= slots
        assert sorted(rec.started) == sorted(toygraph.graph().order)


def _imported(name: str) -> bool:
    return name in sys.modules


def test_pool_workers_preload_modules_and_skip_missing_ones(tmp_path):
    """``preload`` is imported ahead in all workers but one; a module that is not installed is
    skipped, and the build is the same as without preloading."""
    from occa_build.engine.executors import preload

    preload(("json", "no_such_module_xyz"))
    plain = build(toygraph.graph(), spec(), Store(tmp_path / "a"))
    pool = PoolExecutor(2, preload=("colorsys", "no_such_module_xyz"))
    try:
        loaded = build(toygraph.graph(), spec(), Store(tmp_path / "b"), pool)
        seen = {pool.submit(_imported, "colorsys").result() for _ in range(8)}
    finally:
        pool.close()
    assert {n: r.output for n, r in loaded.records.items()} == {n: r.output for n, r in plain.records.items()}
    assert True in seen


def test_pool_workers_run_one_blas_thread_unless_told_otherwise(monkeypatch):
    from occa_build.engine import executors, progress

    monkeypatch.setattr(progress, "worker_init", lambda reports: None)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    executors._worker_start(None)
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ["MKL_NUM_THREADS"] == "1"
    assert os.environ["OMP_NUM_THREADS"] == "3"


@pytest.mark.parametrize("jobs", [1, 2])
def test_task_progress_reaches_the_build_events_from_any_process(tmp_path, jobs):
    from occa_build.engine.executors import make_executor

    g = Graph.of([Task("geo", toygraph.geo, 1, reads=("topology.radius",)),
                  Task("counting", toygraph.counting, 1, deps=("geo",))])
    events: list[tuple[str, str, dict]] = []
    pool = make_executor(jobs)
    try:
        result = build(g, spec(), Store(tmp_path / "p"), executor=pool, on_event=lambda *e: events.append(e))
    finally:
        pool.close()
    assert ran(result) == {"geo", "counting"}
    reports = [(name, info["fraction"], info["message"]) for kind, name, info in events if kind == "progress"]
    assert reports == [("counting", 1 / 3, "step 1"), ("counting", 1.0, "step 3")]  # step 2: rate-limited
    kinds = [kind for kind, name, _ in events if name == "counting"]
    assert kinds == ["start", "progress", "progress", "done"]
    again: list[tuple] = []
    build(g, spec(), Store(tmp_path / "p"), on_event=lambda *e: again.append(e))
    assert not [e for e in again if e[0] == "progress"]  # a cached task reports nothing


def test_progress_outside_a_build_is_a_no_op():
    from occa_build.engine import progress

    progress.current()(0.5, "nobody listens")
    with progress.running("k"):
        progress.current()(0.5, "still nobody")


def test_a_writer_stuck_holding_the_report_pipe_blocks_nobody():
    import multiprocessing as mp

    from occa_build.engine import progress

    pipe = progress.ReportPipe(mp.get_context("forkserver"), timeout=0.05)
    drain = progress.Drain(pipe)
    got: list[tuple] = []
    with progress.listening(lambda *r: got.append(r)):
        assert pipe.put(("k", 0.5, "half"))
        drain.flush()
        assert got == [("k", 0.5, "half")]
        pipe.lock.acquire()  # as if a worker died in the middle of a write
        t0 = time.perf_counter()
        assert not pipe.put(("k", 1.0, "lost"))
        drain.flush()
        assert time.perf_counter() - t0 < 1.0 and got == [("k", 0.5, "half")]
        pipe.lock.release()
    drain.stop()
    assert not drain.thread.is_alive()


def test_process_pool_reports_task_failure(tmp_path):
    g = Graph.of([Task("sneaky", toygraph.sneaky, 1, reads=("sheet.height",))])
    pool = PoolExecutor(2)
    try:
        with pytest.raises(TaskFailed, match="sheet.width"):
            build(g, spec(), Store(tmp_path / "c"), executor=pool)
    finally:
        pool.close()


def test_graph_rejects_cycles_and_unknown_deps():
    with pytest.raises(ValueError, match="cycle"):
        Graph.of([Task("a", toygraph.geo, 1, deps=("b",)), Task("b", toygraph.geo, 1, deps=("a",))])
    with pytest.raises(ValueError, match="unknown task"):
        Graph.of([Task("a", toygraph.geo, 1, deps=("zzz",))])


def test_gc_keeps_the_last_build_and_drops_orphans(store):
    g = toygraph.graph()
    build(g, spec(sheet={"width": 1200}), store)  # an older variant: not any project's last build
    build(g, spec(), store, scope="p")
    before = len(list(store.actions()))
    removed = store.gc(max_age_days=0)
    assert removed["entries"] == before - len(g.order)
    assert ran(build(g, spec(), store)) == set()
    assert store.verify() == []


def test_artifact_bytes_are_deterministic_and_pickle_free():
    import numpy as np

    a = art.Artifact(data={"b": 1, "a": [1.5, "x"]}, arrays={"v": np.arange(6.0).reshape(2, 3)},
                     files={"model/x.obj": b"v 0 0 0\n"}, report={"r": {"n": 2}})
    b = art.Artifact(data={"a": [1.5, "x"], "b": 1}, arrays={"v": np.arange(6.0).reshape(2, 3)},
                     files={"model/x.obj": b"v 0 0 0\n"}, report={"r": {"n": 2}})
    assert art.dumps(a) == art.dumps(b)
    back = art.loads(art.dumps(a))
    assert back.data == a.data and back.files == a.files and back.report == a.report
    assert np.array_equal(back.arrays["v"], a.arrays["v"])
    with pytest.raises(TypeError):
        art.dumps(art.Artifact(arrays={"o": np.array([object()])}))
    for bad in ("../x", "/etc/passwd", "a/../../b", "a\\b", ""):
        with pytest.raises(ValueError):
            art.dumps(art.Artifact(files={bad: b""}))


def test_dask_local_cluster_gives_the_same_outputs(tmp_path):
    pytest.importorskip("distributed")
    from occa_build.engine.executors import DaskExecutor

    serial = build(toygraph.graph(), spec(), Store(tmp_path / "a"))
    ex = DaskExecutor(workers=2)
    try:
        remote = build(toygraph.graph(), spec(), Store(tmp_path / "b"), executor=ex)
        again = build(toygraph.graph(), spec(), Store(tmp_path / "b"), executor=ex)
    finally:
        ex.close()
    assert {n: r.output for n, r in serial.records.items()} == {n: r.output for n, r in remote.records.items()}
    assert ran(remote) == set(toygraph.graph().order) and ran(again) == set()


def test_variants_share_tasks_with_equal_keys(store):
    from occa_build.engine.run import Variant, build_variants

    g = toygraph.graph()
    variants = {f"w{w}": Variant(g, spec(sheet={"width": w})) for w in (900, 1000, 1100)}
    pool = PoolExecutor(2)
    try:
        results = build_variants(variants, store, executor=pool)
    finally:
        pool.close()
    runs = [(v, n) for v, r in results.items() for n in r.ran()]
    shared = {"geo", "coarse", "guide"}
    for name in shared:
        assert sum(1 for _, n in runs if n == name) == 1  # computed once for all three variants
        assert len({r.records[name].key for r in results.values()}) == 1
    assert sorted(v for v, n in runs if n == "nest") == ["w1000", "w1100", "w900"]
