"""Why a task will run: the current key manifest against the last one built for the project."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from occa_build.engine.graph import Graph, InputMissing, action_key, manifest, read_inputs
from occa_build.engine.store import Store


@dataclass(frozen=True)
class Explanation:
    name: str
    status: str  # "cached" | "will run"
    reasons: tuple[str, ...]


def _leaves(obj: Any, prefix: str) -> dict[str, Any]:
    if isinstance(obj, dict) and obj:
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: obj}


def _show(value: Any) -> str:
    import json

    return "(unset)" if value is _MISSING else json.dumps(value, ensure_ascii=False)


_MISSING = object()


def diff_params(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """``["sheet.width 1600 -> 1500", ...]`` for every leaf that changed."""
    a, b = _leaves(old, ""), _leaves(new, "")
    return [
        f"{k} {_show(a.get(k, _MISSING))} -> {_show(b.get(k, _MISSING))}"
        for k in sorted(set(a) | set(b))
        if a.get(k, _MISSING) != b.get(k, _MISSING)
    ]


def _reasons(old: dict[str, Any] | None, new: dict[str, Any], changed_up: list[str]) -> list[str]:
    if old is None:
        return ["never built for this project"]
    reasons = []
    if old.get("schema") != new["schema"]:
        reasons.append(f"key schema {old.get('schema')} -> {new['schema']}")
    if old.get("version") != new["version"]:
        reasons.append(f"code version {old.get('version')} -> {new['version']}")
    if old.get("numerics") != new["numerics"]:
        reasons.append(f"arithmetic {old.get('numerics', '(unrecorded)')} -> {new['numerics']}")
    reasons += diff_params(old.get("params", {}), new["params"])
    for rel, d in sorted(new.get("files", {}).items()):
        if old.get("files", {}).get(rel) != d:
            reasons.append(f"input file {rel} {'changed' if rel in old.get('files', {}) else 'is new'}")
    for lib, ver in sorted(new["env"].items()):
        if old.get("env", {}).get(lib) != ver:
            reasons.append(f"library {lib} {old.get('env', {}).get(lib, '(none)')} -> {ver}")
    old_inputs = old.get("inputs", {})
    for dep, d in sorted(new["inputs"].items()):
        if old_inputs.get(dep) != d and dep not in changed_up:
            reasons.append(f"upstream {dep} changed")
    reasons += [f"upstream {dep} will re-run" for dep in changed_up]
    return reasons


def explain(graph: Graph, spec: Any, store: Store, scope: str, inputs_root: Any = ".") -> list[Explanation]:
    """For each task in order: cached, or the reasons it will run."""
    outputs: dict[str, str] = {}
    out: list[Explanation] = []
    for task in graph:
        unknown = [d for d in task.deps if d not in outputs]
        known = {d: outputs.get(d, "?") for d in task.deps}
        try:
            files = read_inputs(task, spec, inputs_root) if task.files else None
        except InputMissing as exc:
            out.append(Explanation(task.name, "will fail", (str(exc),)))
            continue
        man = manifest(task, spec, known, files)
        record = store.get_node(scope, task.name)
        if not unknown:
            entry = store.get_action(action_key(man))
            if entry is not None:
                outputs[task.name] = entry.output
                out.append(Explanation(task.name, "cached", ()))
                continue
        reasons = _reasons(record and record.get("manifest"), man, unknown)
        if not reasons:
            reasons = ["its cache entry is gone (cache gc, another cache, or a corrupted entry)"]
        out.append(Explanation(task.name, "will run", tuple(reasons)))
    return out
