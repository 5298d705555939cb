"""Design sweeps: variants expand and validate, shared tasks run once, summaries compare."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from conftest import ROOT, run_cli
from occa_build.errors import UserError
from occa_build.load import load
from occa_build.sweep import expand

BASE = (ROOT / "projects" / "catenoid.toml").read_text().replace("time_budget = 5.0", "time_budget = 0.3") + \
    '\n[outputs]\nguide_formats = []\ncut_formats = ["dxf"]\n'


GRID = BASE + """
[sweep]
mode = "grid"
[sweep.parameters]
"relax.tolerance" = [1e-4, 1e-6]
"topology.radius" = [300.0, 320.0]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cat.toml"
    path.write_text(text)
    return path


def test_grid_expands_to_the_product(tmp_path):
    variants = expand(load(write(tmp_path, GRID)))
    assert [v.name for v in variants] == ["v1", "v2", "v3", "v4"]
    combos = {(v.spec.relax.tolerance, v.spec.topology.radius) for v in variants}
    assert combos == {(1e-4, 300.0), (1e-4, 320.0), (1e-6, 300.0), (1e-6, 320.0)}


def test_list_mode_and_errors(tmp_path):
    text = BASE + '[sweep]\nmode = "list"\n[[sweep.variants]]\nname = "wide"\nset = { "sheet.width" = 1200 }\n' \
        '[[sweep.variants]]\nname = "bad"\nset = { "sheet.width" = -5 }\n'
    with pytest.raises(UserError, match=r"sweep variant bad \(sheet.width=-5\): .*sheet.width: expected a positive"):
        expand(load(write(tmp_path, text)))
    with pytest.raises(UserError, match="over limits.max_variants"):
        expand(load(write(tmp_path, GRID.replace("[sweep]", "[limits]\nmax_variants = 3\n[sweep]"))))
    with pytest.raises(UserError, match="no parameters"):
        expand(load(write(tmp_path, BASE + "[sweep]\n")))
    with pytest.raises(UserError, match="unknown key"):
        expand(load(write(tmp_path, BASE + '[sweep.parameters]\n"sheet.widht" = [1, 2]\n')))


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sweep_runs_shared_tasks_once_and_summarises(tmp_path, jobs):
    proj = write(tmp_path, GRID)
    res = run_cli("sweep", str(proj), "--jobs", jobs, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "build" / "catenoid-sweep"
    report = json.loads((out / "report.json").read_text())
    ran = report["run"]["tasks_ran"]
    assert ran["base_mesh"] == 2 and ran["subdivided"] == 2  # one per radius, shared across tolerances
    assert ran["relaxed"] == 4
    rows = list(csv.DictReader(io.StringIO((out / "summary.csv").read_text())))
    assert [r["variant"] for r in rows] == ["v1", "v2", "v3", "v4"]
    for r in rows:
        variant = json.loads((out / "variants" / r["variant"] / "report.json").read_text())
        assert float(r["area_m2"]) == pytest.approx(variant["relax"]["area"] / 1e6, rel=1e-5)
    html = (out / "summary.html").read_text()
    assert html.count("<tr>") == 5 and "<svg" in html
