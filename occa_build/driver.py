"""A build of one project: load, run the graph against the cache, write the build folder."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occa_build import __version__
from occa_build.engine.canonical import digest, pretty_json
from occa_build.engine.executors import make_executor
from occa_build.engine.graph import Graph
from occa_build.engine.run import BuildResult, Event, build, load_output
from occa_build.engine.store import Store
from occa_build.errors import UserError
from occa_build.load import Loaded


def safe_name(text: str, fallback: str = "project") -> str:
    """A file-name-safe form of a user string: no separators, no '..', no leading dot."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip(".-")
    name = re.sub(r"\.{2,}", ".", name)[:64].strip(".-")
    return name or fallback


def scope_of(project: Path) -> str:
    """Which project a cache's explain records belong to (its absolute path)."""
    return digest(str(project.resolve()).encode())[3:19]


def default_out(loaded: Loaded) -> Path:
    return Path("build") / safe_name(loaded.spec.project.name)


@dataclass(frozen=True)
class Built:
    out: Path
    result: BuildResult
    seconds: float
    files: int


def collect(store: Store, graph: Graph, result: BuildResult, loaded: Loaded, spec: Any = None) -> dict[str, bytes]:
    """Every task's files plus report.json, merged; two tasks writing one path is a bug."""
    files: dict[str, bytes] = {}
    sections: dict[str, Any] = {}
    for name in graph.order:
        art = load_output(store, result, name)
        for rel, payload in art.files.items():
            if rel in files or rel == "report.json":
                raise RuntimeError(f"two tasks write {rel}")
            files[rel] = payload
        for section, value in art.report.items():
            if section in sections:
                raise RuntimeError(f"two tasks report section {section!r}")
            sections[section] = value
    report = {
        "tool": {"name": "occa-build", "version": __version__},
        "project": {"name": (spec or loaded.spec).project.name, "file": loaded.path.name},
        **sections,
        "tasks": {
            r.name: {"status": r.status, "seconds": round(r.seconds, 4),
                     "compute_seconds": round(r.compute_seconds, 4), "key": r.key, "output": r.output}
            for r in result.records.values()
        },
    }
    files["report.json"] = pretty_json(report)
    return files


@contextlib.contextmanager
def running(store: Store, jobs: int, executor: str, scheduler: str | None,
            preload: tuple[str, ...] = ()) -> Iterator[Any]:
    """An executor for one build, with the cache held against gc; closed however the build ends."""
    try:
        pool = make_executor(jobs, executor, scheduler, preload)
    except (RuntimeError, OSError) as exc:
        raise UserError(f"--executor {executor}: {exc}") from None
    try:
        with store.shared():
            yield pool
    finally:
        pool.close()


def build_project(
    loaded: Loaded,
    graph: Graph,
    store: Store,
    out: Path,
    jobs: int = 1,
    on_event: Event | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    stamp_key: str | None = None,
) -> Built:
    """Build one project into ``out``; with ``stamp_key``, stamp it for the no-op check (engine.stamp)."""
    from occa_build.engine.outputs import write_tree

    t0 = time.perf_counter()
    with running(store, jobs, executor, scheduler, graph.preload) as pool:
        result = build(graph, loaded.spec, store, pool, scope=scope_of(loaded.path),
                       on_event=on_event, read=graph.order, inputs_root=loaded.folder)
        files = collect(store, graph, result, loaded)
    write_tree(out, files)
    built = Built(out, result, time.perf_counter() - t0, len(files))
    if stamp_key:
        _stamp(loaded, graph, store, built, files["report.json"], stamp_key)
    return built


def _stamp(loaded: Loaded, graph: Graph, store: Store, built: Built, report: bytes, key: str) -> None:
    """Record the finished build so that an unchanged rebuild of it returns at once."""
    import json

    from occa_build.engine import stamp
    from occa_build.engine.graph import input_paths

    noop = json.loads(report)
    for rec in noop["tasks"].values():
        rec.update(status="cached", seconds=0.0)
    inputs = sorted({loaded.folder / rel for t in graph.tasks.values() for _, rel in input_paths(t, loaded.spec)})
    entries = [store.entry_files(r.key, r.output) for r in built.result.records.values()]
    summary = {"out": str(built.out), "files": built.files, "tasks": len(built.result.records)}
    stamp.record(store.root, key, loaded.path, inputs, built.out, [a for a, _ in entries], [b for _, b in entries],
                 summary, pretty_json(noop))


@dataclass(frozen=True)
class Swept:
    out: Path
    results: dict[str, BuildResult]
    seconds: float
    variants: int


def sweep_project(
    loaded: Loaded,
    graph: Graph,
    store: Store,
    out: Path,
    jobs: int = 1,
    on_event: Event | None = None,
    executor: str = "local",
    scheduler: str | None = None,
) -> Swept:
    """Build every sweep variant as one union graph; write summary.csv, summary.html, variants/."""
    import json

    from occa_build import sweep
    from occa_build.engine.outputs import write_tree
    from occa_build.engine.run import Variant, build_variants

    t0 = time.perf_counter()
    variants = sweep.expand(loaded)
    scope = scope_of(loaded.path)
    plan = {v.name: Variant(graph, v.spec, f"{scope}.{v.name}", frozenset(graph.order), loaded.folder)
            for v in variants}
    files: dict[str, bytes] = {}
    reports: dict[str, dict[str, Any]] = {}
    with running(store, jobs, executor, scheduler, graph.preload) as pool:
        results = build_variants(plan, store, pool, on_event)
        for v in variants:
            tree = collect(store, graph, results[v.name], loaded, v.spec)
            reports[v.name] = json.loads(tree["report.json"])
            files.update({f"variants/{v.name}/{rel}": data for rel, data in tree.items()})
    rows = sweep.summary_rows(variants, reports)
    files["summary.csv"] = sweep.summary_csv(rows)
    files["summary.html"] = sweep.summary_html(loaded.spec.project.name, rows)
    ran = {n: sum(1 for r in results.values() if r.records[n].status == "ran") for n in graph.order}
    files["report.json"] = pretty_json({
        "tool": {"name": "occa-build", "version": __version__},
        "project": {"name": loaded.spec.project.name, "file": loaded.path.name},
        "variants": [{"name": v.name, "changes": v.overrides} for v in variants],
        "summary": rows,
        "run": {"tasks_ran": ran},
    })
    write_tree(out, files)
    return Swept(out, results, time.perf_counter() - t0, len(variants))
