"""Running a graph against a store: keys top-down, hits skipped, misses executed once."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from occa_build import numerics
from occa_build.engine import progress
from occa_build.engine.artifact import Artifact, dumps, loads
from occa_build.engine.executors import Executor, SerialExecutor
from occa_build.engine.graph import Graph, SpecView, Task, action_key, manifest, read_inputs
from occa_build.engine.store import CorruptEntry, Store

Event = Callable[[str, str, dict[str, Any]], None]


@dataclass(frozen=True)
class TaskRecord:
    name: str
    status: str  # "ran" | "cached"
    key: str
    output: str
    seconds: float  # wall time of this task in this build
    compute_seconds: float  # time the task took when it was computed


@dataclass
class BuildResult:
    records: dict[str, TaskRecord] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    payloads: dict[str, bytes] = field(default_factory=dict)  # verified bytes of outputs asked for
    manifests: dict[str, dict[str, Any]] = field(default_factory=dict)

    def ran(self) -> list[str]:
        return [n for n, r in self.records.items() if r.status == "ran"]


class TaskFailed(Exception):
    """A task raised; ``cause`` is the original exception."""

    def __init__(self, task: str, cause: BaseException):
        super().__init__(task, cause)
        self.task = task
        self.cause = cause

    def __str__(self) -> str:
        return f"task {self.task}: {self.cause}"


def execute(
    root: str, task: Task, spec: Any, key: str, man: dict[str, Any], upstream: dict[str, str],
    files: dict[str, bytes] | None = None,
) -> tuple[str, str, float, list[str]]:
    """Run one task unless its key is cached; the unit of work every executor ships.

    Returns (output digest, status, compute seconds, warnings). Raises CorruptEntry when an
    upstream blob fails verification (the caller rebuilds it), TaskFailed when the task raises.
    """
    warnings: list[str] = []
    store = Store(root, warn=warnings.append)
    entry = store.get_action(key)
    if entry is not None:
        return entry.output, "cached", entry.seconds, warnings
    with store.lock(key):
        entry = store.get_action(key)
        if entry is not None:
            return entry.output, "cached", entry.seconds, warnings
        inputs = {name: loads(store.get_blob(d)) for name, d in sorted(upstream.items())}
        t0 = time.perf_counter()
        try:
            if "numerics" in man:
                numerics.check(man["numerics"])
            extra = {"files": files or {}} if task.files else {}
            with progress.running(key):
                artifact = task.fn(SpecView(spec, task.reads), **inputs, **extra)
        except Exception as exc:
            raise TaskFailed(task.name, exc) from exc
        if not isinstance(artifact, Artifact):
            raise TaskFailed(task.name, TypeError(f"returned {type(artifact).__name__}, not Artifact"))
        seconds = time.perf_counter() - t0
        payload = dumps(artifact)
        output = store.put_blob(payload)
        store.put_action(key, output, len(payload), man, seconds)
        return output, "ran", seconds, warnings


@dataclass(frozen=True)
class Variant:
    """One project variant of a (possibly multi-variant) build."""

    graph: Graph
    spec: Any
    scope: str | None = None
    read: frozenset[str] = frozenset()
    inputs_root: Any = "."


def build(
    graph: Graph,
    spec: Any,
    store: Store,
    executor: Executor | None = None,
    scope: str | None = None,
    on_event: Event | None = None,
    read: Iterable[str] = (),
    inputs_root: Any = ".",
    attempts: int = 3,
) -> BuildResult:
    """Bring every task of ``graph`` up to date; a corrupted entry met on the way is rebuilt.

    The outputs of the tasks named in ``read`` are read back and re-hashed (they land in
    ``result.payloads``); a hit whose bytes fail that check is quarantined and recomputed.
    """
    variant = Variant(graph, spec, scope, frozenset(read), inputs_root)
    return build_variants({"": variant}, store, executor, on_event, attempts)[""]


def build_variants(
    variants: dict[str, Variant],
    store: Store,
    executor: Executor | None = None,
    on_event: Event | None = None,
    attempts: int = 3,
) -> dict[str, BuildResult]:
    """Build several variants as one union graph: a task whose key two variants share runs once.

    ``on_event(kind, label, info)`` gets "start", "progress" and "done"; progress that pool
    workers report arrives on a helper thread, ahead of its task's "done"."""
    executor = executor or SerialExecutor()
    emit = on_event or (lambda *a: None)
    with store.shared():
        for attempt in range(attempts):
            try:
                results = _build_once(variants, store, executor, emit)
                break
            except CorruptEntry as exc:
                if attempt == attempts - 1:
                    raise
                store.warn(f"cache: {exc}; rebuilding")
        for vname, v in variants.items():
            result = results[vname]
            if v.scope is not None:
                for name, rec in result.records.items():
                    store.put_node(v.scope, name, {"key": rec.key, "output": rec.output,
                                                   "manifest": result.manifests[name]})
            for w in result.warnings:
                store.warn(w)
    return results


def _verified_hit(store: Store, key: str, verify: bool) -> tuple[Any, bytes | None]:
    entry = store.get_action(key)
    if entry is None or not verify:
        return entry, None
    try:
        return entry, store.get_blob(entry.output)
    except CorruptEntry:
        store.quarantine(store._action_path(key), f"action entry {key} points at a corrupted blob")
        return None, None


def _label(vname: str, name: str) -> str:
    return f"{vname}/{name}" if vname else name


def _build_once(
    variants: dict[str, Variant], store: Store, executor: Executor, emit: Event
) -> dict[str, BuildResult]:
    labels: dict[str, list[str]] = {}  # action key -> the variants' task labels waiting on it

    def report(key: str, fraction: float, message: str) -> None:
        for label in list(labels.get(key, ())):
            emit("progress", label, {"fraction": fraction, "message": message})

    with progress.listening(report):
        return _schedule(variants, store, executor, emit, labels)


def _schedule(
    variants: dict[str, Variant], store: Store, executor: Executor, emit: Event, labels: dict[str, list[str]]
) -> dict[str, BuildResult]:
    """Settle hits and shared keys at once; hand the rest to the executor, at most
    ``executor.slots`` at a time, highest ``Graph.ranks`` first (ties in graph order)."""
    results = {v: BuildResult() for v in variants}
    pending = [(v, n) for v in variants for n in variants[v].graph.order]
    position = {vn: i for i, vn in enumerate(pending)}
    rank = {(v, n): r for v in variants for n, r in variants[v].graph.ranks().items()}
    queue: dict[str, list[Any]] = {}  # key -> [rank, position, arguments of execute, waiters]
    running: dict[Any, list[tuple[str, str, str, float]]] = {}
    inflight: dict[str, Any] = {}
    done: dict[str, tuple[str, float]] = {}
    slots = getattr(executor, "slots", None)

    def finish(vname: str, name: str, rec: TaskRecord) -> None:
        result = results[vname]
        result.records[name] = rec
        if name in variants[vname].read and name not in result.payloads:
            result.payloads[name] = store.get_blob(rec.output)
        emit("done", _label(vname, name), {"status": rec.status})

    while pending or running or queue:
        ready = [(v, n) for v, n in pending
                 if all(d in results[v].records for d in variants[v].graph.tasks[n].deps)]
        for vname, name in ready:
            pending.remove((vname, name))
            var, result = variants[vname], results[vname]
            task = var.graph.tasks[name]
            files = read_inputs(task, var.spec, var.inputs_root) if task.files else None
            man = manifest(task, var.spec, {d: result.records[d].output for d in task.deps}, files)
            result.manifests[name] = man
            key = action_key(man)
            t0 = time.perf_counter()
            if key in done:
                output, compute = done[key]
                finish(vname, name, TaskRecord(name, "cached", key, output, 0.0, compute))
                continue
            if key in inflight:
                running[inflight[key]].append((vname, name, key, t0))
                labels[key] = [*labels.get(key, ()), _label(vname, name)]
                continue
            if key in queue:
                queue[key][3].append((vname, name, key, t0))
                queue[key][0] = max(queue[key][0], rank[vname, name])
                continue
            entry, payload = _verified_hit(store, key, name in var.read)
            if entry is not None:
                if payload is not None:
                    result.payloads[name] = payload
                store.touch(key)
                done[key] = (entry.output, entry.seconds)
                finish(vname, name, TaskRecord(name, "cached", key, entry.output,
                                               time.perf_counter() - t0, entry.seconds))
                continue
            upstream = {d: result.records[d].output for d in task.deps}
            queue[key] = [rank[vname, name], position[vname, name],
                          (str(store.root), task, var.spec, key, man, upstream, files), [(vname, name, key, t0)]]
        while queue and (slots is None or len(running) < slots):
            key = min(queue, key=lambda k: (-queue[k][0], queue[k][1]))
            _, _, args, waiters = queue.pop(key)
            for vname, name, _, _ in waiters:
                emit("start", _label(vname, name), {})
            labels[key] = [_label(vname, name) for vname, name, _, _ in waiters]
            fut = executor.submit(execute, *args)
            inflight[key] = fut
            running[fut] = waiters
        if not running:
            continue
        for fut in executor.wait_any(list(running)):
            waiters = running.pop(fut)
            try:
                output, status, compute, warnings = fut.result()
            except BaseException:
                executor.cancel(list(running))
                raise
            for i, (vname, name, key, t0) in enumerate(waiters):
                inflight.pop(key, None)
                labels.pop(key, None)
                done[key] = (output, compute)
                if i == 0:
                    results[vname].warnings.extend(warnings)
                finish(vname, name, TaskRecord(name, status if i == 0 else "cached", key, output,
                                               time.perf_counter() - t0, compute))
    for vname, result in results.items():
        result.records = {n: result.records[n] for n in variants[vname].graph.order}
    return results


def load_output(store: Store, result: BuildResult, name: str) -> Artifact:
    payload = result.payloads.get(name)
    return loads(payload if payload is not None else store.get_blob(result.records[name].output))
