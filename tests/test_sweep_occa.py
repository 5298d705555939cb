"""The Occa project's own 6-variant sweep on the process pool and on a local Dask cluster (slow)."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import pytest

from conftest import ROOT, run_cli, tree_bytes
from occa_build.fabrication.materials import find_material

# the project as shipped, its sweep included; a 1 s nesting budget, cut files as DXF and the guide
# as HTML keep it quick
OCCA, _budgets = re.subn(r"(?m)^time_budget = [0-9.]+", "time_budget = 1.0",
                         (ROOT / "projects" / "occa.toml").read_text())
assert _budgets == 1, "projects/occa.toml should set sheet.time_budget once"
OCCA += '\n[outputs]\nguide_formats = ["html"]\ncut_formats = ["dxf"]\n'


def sweep(tmp_path: Path, name: str, *flags: str) -> Path:
    proj = tmp_path / "occa.toml"
    proj.write_text(OCCA)
    out = tmp_path / name
    res = run_cli("sweep", str(proj), "--out", str(out), "--cache", str(tmp_path / f"cache-{name}"), *flags,
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.slow
def test_occa_sweep_is_the_same_on_the_pool_and_on_dask(tmp_path):
    pool = sweep(tmp_path, "pool", "--jobs", "2")
    dask = sweep(tmp_path, "dask", "--executor", "dask", "--workers", "2")
    for out in (pool, dask):
        ran = json.loads((out / "report.json").read_text())["run"]["tasks_ran"]
        assert ran["base_mesh"] == ran["subdivided"] == ran["relaxed"] == 1  # one geometry for all six
        assert ran["splices"] == ran["fabrication"] == 3  # one per bay, shared by both materials
        assert ran["nest_inner"] == ran["nest_outer"] == 3  # one per sheet size: nesting reads no material
        assert ran["nesting"] == ran["cutfiles"] == ran["assembly"] == 6
    assert (pool / "summary.csv").read_bytes() == (dask / "summary.csv").read_bytes()
    assert (pool / "summary.html").read_bytes() == (dask / "summary.html").read_bytes()
    assert tree_bytes(pool / "variants") == tree_bytes(dask / "variants")  # every file, every variant

    rows = {r["variant"]: r for r in csv.DictReader(io.StringIO((pool / "summary.csv").read_text()))}
    assert len(rows) == 6
    ratio = find_material("PETG").density / find_material("PVC").density
    for size in ("paper", "tall", "wide"):
        pvc, petg = rows[f"{size}-pvc"], rows[f"{size}-petg"]
        assert float(petg["mass_kg"]) == pytest.approx(ratio * float(pvc["mass_kg"]), rel=1e-3)
        assert pvc["parts"] == petg["parts"] and pvc["sheets"] == petg["sheets"]
    parts = [int(rows[f"{size}-pvc"]["parts"]) for size in ("paper", "tall", "wide")]
    assert parts[0] > parts[1] > parts[2] >= 196  # a larger bay, fewer splices; never fewer pieces than strips
