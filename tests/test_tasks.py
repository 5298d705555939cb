"""The real task graph: every task reads exactly the spec fields it declares."""

from __future__ import annotations

from conftest import ROOT
from occa_build import tasks
from occa_build.engine.graph import SpecView, read_inputs
from occa_build.load import load

PROJECTS = [ROOT / "projects" / f"{name}.toml" for name in ("catenoid", "catenoid-from-photo", "mesh")]


def quick(spec):
    """The project with a short nesting search and an HTML-only guide."""
    return spec.model_copy(update={
        "sheet": spec.sheet.model_copy(update={"time_budget": 0.2}),
        "outputs": spec.outputs.model_copy(update={"guide_formats": ["html"]}),
    })


def covered(declared: str, reads: set[str]) -> bool:
    return any(r == declared or r.startswith(declared + ".") or declared.startswith(r + ".") for r in reads)


def test_tasks_read_what_they_declare_and_nothing_else():
    """No task reads an undeclared field (the view raises); every declared field is read by the
    task in at least one sample project (reads may depend on the project, e.g. photos or not)."""
    used: dict[str, set[str]] = {}
    for project in PROJECTS:
        spec = quick(load(project).spec)
        outputs = {}
        for task in tasks.graph():
            view = SpecView(spec, task.reads)
            extra = {"files": read_inputs(task, spec, project.parent)} if task.files else {}
            outputs[task.name] = task.fn(view, **{d: outputs[d] for d in task.deps}, **extra)
            used.setdefault(task.name, set()).update(view.reads)
    for task in tasks.graph():
        unused = [d for d in task.reads if not covered(d, used[task.name])]
        assert not unused, f"{task.name} declares {unused} but never reads them (needless re-runs)"


def test_graph_is_a_dag_with_documented_tasks():
    g = tasks.graph()
    assert g.order[:2] == ["capture", "base_mesh"]
    assert all(t.doc and t.version >= 1 for t in g)


def test_rivet_diameter_change_reruns_only_fabrication_and_what_follows(tmp_path):
    from occa_build.engine.run import build
    from occa_build.engine.store import Store

    spec = quick(load(ROOT / "projects" / "catenoid.toml").spec)
    g = tasks.graph()
    store = Store(tmp_path / "cache")
    build(g, spec, store, inputs_root=ROOT / "projects")
    changed = spec.model_copy(update={"rivets": spec.rivets.model_copy(update={"diameter": 3.5})})
    result = build(g, changed, store, inputs_root=ROOT / "projects")
    ran = set(result.ran())
    assert "fabrication" in ran
    assert ran <= {"fabrication"} | g.dependants("fabrication")
    assert not ran & {"base_mesh", "subdivided", "relaxed", "model"}
