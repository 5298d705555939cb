"""The task graph: tasks declare what they read, networkx orders them, keys name their work."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from occa_build.engine.artifact import Artifact
from occa_build.engine.canonical import digest_json

KEY_SCHEMA = 1


class UndeclaredRead(AttributeError):
    """A task read a spec field it did not declare (its cache key would miss that field)."""


@dataclass(frozen=True)
class Task:
    """A pure function ``fn(params, **upstream) -> Artifact`` and what its result depends on.

    ``reads`` are dotted spec paths (``"sheet.width"``, or a whole section ``"sheet"``);
    ``deps`` name upstream tasks, passed to ``fn`` as keyword arguments; ``libs`` are the
    distributions whose versions can change the bytes it writes. ``files`` are spec paths whose
    values name input files (a path or a list of paths, relative to the project folder): their
    bytes are hashed into the key and handed to ``fn`` as ``files={path: bytes}``. ``cost`` is
    a rough guess of its seconds of work, used only to start long chains first (never in keys).
    """

    name: str
    fn: Callable[..., Artifact]
    version: int
    reads: tuple[str, ...] = ()
    deps: tuple[str, ...] = ()
    libs: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    doc: str = ""
    cost: float = 0.1


class InputMissing(Exception):
    """An input file named in the spec cannot be read."""


def input_paths(task: Task, spec: Any) -> list[tuple[str, str]]:
    """(spec path, relative file path) for every input file the task names, in order."""
    out = []
    for sp in task.files:
        value = _get_or_none(spec, sp)
        for rel in ([] if value is None else [value] if isinstance(value, str) else list(value)):
            out.append((sp, rel))
    return out


def read_inputs(task: Task, spec: Any, root: Any) -> dict[str, bytes]:
    """The bytes of the task's input files, keyed by the relative path the spec gives."""
    from pathlib import Path

    contents: dict[str, bytes] = {}
    for sp, rel in input_paths(task, spec):
        try:
            contents[rel] = (Path(root) / rel).read_bytes()
        except FileNotFoundError:
            raise InputMissing(f"{sp}: {rel!r} not found") from None
        except OSError as exc:
            raise InputMissing(f"{sp}: {rel!r} cannot be read: {exc.strerror}") from None
    return contents


def _get(obj: Any, path: str) -> Any:
    for part in path.split("."):
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    return obj


def _get_or_none(obj: Any, path: str) -> Any:
    """A spec value, or None where the path does not exist (e.g. a field of another topology kind)."""
    try:
        return _get(obj, path)
    except (AttributeError, KeyError):
        return None


def jsonable(value: Any) -> Any:
    """Spec values as plain JSON data (pydantic models dumped in JSON mode)."""
    dump = getattr(value, "model_dump", None)
    if dump is not None:
        return dump(mode="json")
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    return value


class SpecView:
    """Read-tracking view of a spec: only declared paths (and what lies below them) resolve."""

    __slots__ = ("_obj", "_prefix", "_allowed", "_reads")

    def __init__(self, obj: Any, allowed: Iterable[str], prefix: str = "", reads: set[str] | None = None):
        self._obj = obj
        self._prefix = prefix
        self._allowed = frozenset(allowed)
        self._reads = set() if reads is None else reads

    @property
    def reads(self) -> set[str]:
        return self._reads

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        path = f"{self._prefix}{name}"
        value = getattr(self._obj, name)
        if any(path == a or path.startswith(a + ".") for a in self._allowed):
            self._reads.add(path)
            return value
        if any(a.startswith(path + ".") for a in self._allowed):
            return SpecView(value, self._allowed, path + ".", self._reads)
        raise UndeclaredRead(f"reads '{path}', which it does not declare")


@functools.cache
def lib_version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


def manifest(task: Task, spec: Any, upstream: dict[str, str], files: dict[str, bytes] | None = None) -> dict[str, Any]:
    """Every ingredient of a task's key, as canonical data (stored with the entry, for explain)."""
    from occa_build import numerics
    from occa_build.engine.canonical import digest

    man = {
        "schema": KEY_SCHEMA,
        "task": task.name,
        "version": task.version,
        "params": {p: jsonable(_get_or_none(spec, p)) for p in sorted(task.reads)},
        "inputs": {d: upstream[d] for d in sorted(task.deps)},
        "env": {lib: lib_version(lib) for lib in sorted(task.libs)},
        "numerics": numerics.signature(),
    }
    if task.files:
        man["files"] = {rel: digest(data) for rel, data in sorted((files or {}).items())}
    return man


def action_key(man: dict[str, Any]) -> str:
    return digest_json(man)


@dataclass
class Graph:
    """Tasks wired into a networkx DiGraph; iteration is in a deterministic topological order.
    ``preload`` names modules the tasks import, which pool workers may import ahead."""

    tasks: dict[str, Task]
    preload: tuple[str, ...] = ()
    dag: nx.DiGraph = field(init=False)
    order: list[str] = field(init=False)

    def __post_init__(self) -> None:
        dag = nx.DiGraph()
        for name in sorted(self.tasks):
            dag.add_node(name)
            for dep in self.tasks[name].deps:
                if dep not in self.tasks:
                    raise ValueError(f"task {name!r} depends on unknown task {dep!r}")
                dag.add_edge(dep, name)
        if not nx.is_directed_acyclic_graph(dag):
            cycle = " -> ".join(u for u, _ in nx.find_cycle(dag))
            raise ValueError(f"task graph has a cycle: {cycle}")
        self.dag = dag
        self.order = list(nx.lexicographical_topological_sort(dag))

    @classmethod
    def of(cls, tasks: Iterable[Task], preload: Iterable[str] = ()) -> "Graph":
        tasks = list(tasks)
        by_name = {t.name: t for t in tasks}
        if len(by_name) != len(tasks):
            raise ValueError("two tasks share a name")
        return cls(by_name, tuple(preload))

    def __iter__(self):
        return (self.tasks[n] for n in self.order)

    def upto(self, targets: Iterable[str]) -> "Graph":
        """The sub-graph needed for ``targets``."""
        keep = set()
        for t in targets:
            if t not in self.tasks:
                raise KeyError(t)
            keep |= nx.ancestors(self.dag, t) | {t}
        return Graph({n: self.tasks[n] for n in keep}, self.preload)

    def ranks(self) -> dict[str, float]:
        """Each task's cost plus the costliest chain of dependants after it: of the tasks ready
        at once, those with the highest rank hold up the build's end the most."""
        rank: dict[str, float] = {}
        for name in reversed(self.order):
            rank[name] = self.tasks[name].cost + max((rank[d] for d in self.dag.successors(name)), default=0.0)
        return rank

    def dependants(self, name: str) -> set[str]:
        return set(nx.descendants(self.dag, name))
