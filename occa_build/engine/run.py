"""Running a graph against a store: keys top-down, hits skipped, misses executed once."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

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
            extra = {"files": files or {}} if task.files else {}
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
    read = set(read)
    executor = executor or SerialExecutor()
    emit = on_event or (lambda *a: None)
    with store.shared():
        for attempt in range(attempts):
            try:
                result = _build_once(graph, spec, store, executor, emit, read, inputs_root)
                break
            except CorruptEntry as exc:
                if attempt == attempts - 1:
                    raise
                store.warn(f"cache: {exc}; rebuilding")
        if scope is not None:
            for name, rec in result.records.items():
                store.put_node(scope, name, {"key": rec.key, "output": rec.output, "manifest": result.manifests[name]})
        for w in result.warnings:
            store.warn(w)
    return result




def _verified_hit(store: Store, key: str, verify: bool) -> tuple[Any, bytes | None]:
    entry = store.get_action(key)
    if entry is None or not verify:
        return entry, None
    try:
        return entry, store.get_blob(entry.output)
    except CorruptEntry:
        store.quarantine(store._action_path(key), f"action entry {key} points at a corrupted blob")
        return None, None


def _build_once(
    graph: Graph, spec: Any, store: Store, executor: Executor, emit: Event, read: set[str], inputs_root: Any
) -> BuildResult:
    result = BuildResult()
    pending = list(graph.order)
    running: dict[Any, tuple[str, str, float]] = {}
    while pending or running:
        for name in [n for n in pending if all(d in result.records for d in graph.tasks[n].deps)]:
            pending.remove(name)
            task = graph.tasks[name]
            files = read_inputs(task, spec, inputs_root) if task.files else None
            man = manifest(task, spec, {d: result.records[d].output for d in task.deps}, files)
            result.manifests[name] = man
            key = action_key(man)
            t0 = time.perf_counter()
            entry, payload = _verified_hit(store, key, name in read)
            if entry is not None:
                if payload is not None:
                    result.payloads[name] = payload
                store.touch(key)
                result.records[name] = TaskRecord(name, "cached", key, entry.output,
                                                  time.perf_counter() - t0, entry.seconds)
                emit("done", name, {"status": "cached"})
                continue
            emit("start", name, {})
            upstream = {d: result.records[d].output for d in task.deps}
            fut = executor.submit(execute, str(store.root), task, spec, key, man, upstream, files)
            running[fut] = (name, key, t0)
        if not running:
            continue
        for fut in executor.wait_any(list(running)):
            name, key, t0 = running.pop(fut)
            try:
                output, status, compute, warnings = fut.result()
            except BaseException:
                executor.cancel(list(running))
                raise
            result.warnings.extend(warnings)
            result.records[name] = TaskRecord(name, status, key, output, time.perf_counter() - t0, compute)
            if name in read:
                result.payloads[name] = store.get_blob(output)
            emit("done", name, {"status": status})
    result.records = {n: result.records[n] for n in graph.order}
    return result


def load_output(store: Store, result: BuildResult, name: str) -> Artifact:
    payload = result.payloads.get(name)
    return loads(payload if payload is not None else store.get_blob(result.records[name].output))
