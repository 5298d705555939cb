"""The real task graph: every task reads exactly the spec fields it declares."""

from __future__ import annotations

import pytest

from conftest import ROOT
from occa_build import tasks
from occa_build.engine.graph import SpecView, read_inputs
from occa_build.load import load

PROJECTS = sorted((ROOT / "projects").glob("*.toml"))


def covered(declared: str, reads: set[str]) -> bool:
    return any(r == declared or r.startswith(declared + ".") or declared.startswith(r + ".") for r in reads)


@pytest.mark.parametrize("project", PROJECTS, ids=[p.stem for p in PROJECTS])
def test_tasks_read_what_they_declare_and_nothing_else(project):
    spec = load(project).spec
    outputs = {}
    for task in tasks.graph():
        view = SpecView(spec, task.reads)  # an undeclared read raises UndeclaredRead
        extra = {"files": read_inputs(task, spec, project.parent)} if task.files else {}
        outputs[task.name] = task.fn(view, **{d: outputs[d] for d in task.deps}, **extra)
        unused = [d for d in task.reads if not covered(d, view.reads)]
        assert not unused, f"{task.name} declares {unused} but never reads them (needless re-runs)"


def test_graph_is_a_dag_with_documented_tasks():
    g = tasks.graph()
    assert g.order[0] == "base_mesh"
    assert all(t.doc and t.version >= 1 for t in g)
