"""Every example project builds end to end (slow: full builds, run in CI)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from occa_build import driver, tasks
from occa_build.engine.store import Store
from occa_build.load import load

PROJECTS = sorted(p.stem for p in (ROOT / "projects").glob("*.toml"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One cache for the module: the Occa acceptance test reuses the end-to-end build's tasks."""
    return tmp_path_factory.mktemp("cache")


def build(name: str, tmp: Path, cache: Path) -> dict:
    loaded = load(ROOT / "projects" / f"{name}.toml")
    out = tmp / name
    driver.build_project(loaded, tasks.graph(), Store(cache), out)
    return json.loads((out / "report.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("name", PROJECTS)
def test_project_builds_end_to_end(name, tmp_path, cache):
    spec = load(ROOT / "projects" / f"{name}.toml").spec
    report = build(name, tmp_path, cache)
    relax = report["relax"]
    assert relax["converged"] and relax["max_curvature"] < spec.relax.tolerance
    assert report["parts"] > 0 and report["sheets"] > 0 and not report["nesting"]["unplaced"]
    assert report["singular_vertices"] == 0
    assert (tmp_path / name / "guide" / "guide.pdf").stat().st_size > 0
    placed = [t for st in report["steps"] for t in st["strips"]]
    assert len(placed) == len(set(placed)) == report["strips"]["inner"] + report["strips"]["outer"]


@pytest.mark.slow
def test_occa_matches_the_paper(tmp_path, cache):
    from occa_build.geometry import quadmesh

    report = build("occa", tmp_path, cache)
    assert report["base"]["quads"] == 21 * 8 * 4
    assert report["subdivision"]["quads"] == 1344 and report["subdivision"]["odd_valence_vertices"] == 0
    assert report["strips"]["inner"] == report["strips"]["inner_closed"] == 84
    assert report["strips"]["outer"] == report["strips"]["outer_open"] == 112
    assert report["fabrication"]["counts"]["rivets.crossing"] == 1344
    assert report["closure_tabs"] == 84
    masses = [g["mass_kg"] for g in report["groups"]]
    assert len(masses) == 4 and max(masses) / min(masses) - 1 <= 0.15
    loads = [h["load_kg"] for h in report["assembly"]["hanging_points"]]
    assert len(loads) == 4 and min(loads) > 0
    verts, faces = [], []
    for line in (tmp_path / "occa" / "model" / "surface.obj").read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:]])
        elif line.startswith("f "):
            faces.append([int(x) - 1 for x in line.split()[1:]])
    faces = np.array(faces)
    assert np.all(quadmesh.valence(faces, len(verts)) % 2 == 0)
    assert len(quadmesh.boundary_loops(faces)) == 14  # the open ends


@pytest.mark.slow
def test_occa_sheet_size_change_reruns_only_nesting_and_what_follows(cache):
    """On the real graph: Occa's parts are cut to its cutter bay, so a larger sheet only re-nests."""
    from occa_build.engine.run import build as run

    loaded = load(ROOT / "projects" / "occa.toml")
    g = tasks.graph()
    first = run(g, loaded.spec, Store(cache), inputs_root=ROOT / "projects")
    spec = loaded.spec.model_copy(update={"sheet": loaded.spec.sheet.model_copy(update={"width": 1250.0})})
    second = run(g, spec, Store(cache), inputs_root=ROOT / "projects")
    ran = set(second.ran())
    nests = {"nest_inner", "nest_outer"}
    assert nests | {"nesting"} <= ran and ran <= nests | g.dependants("nest_inner") | g.dependants("nest_outer")
    assert second.records["fabrication"].output == first.records["fabrication"].output
    assert second.records["nesting"].output != first.records["nesting"].output
