"""The command line end to end on the catenoid project: outputs, caching, determinism, errors."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli, tree_bytes

FULL = (ROOT / "projects" / "catenoid.toml").read_text()
# the example with a short nesting search and no PDF, so the many builds here stay quick
CATENOID = FULL.replace("time_budget = 5.0", "time_budget = 0.5") + '\n[outputs]\nguide_formats = ["html"]\n'


@pytest.fixture
def proj(tmp_path: Path) -> Path:
    path = tmp_path / "catenoid.toml"
    path.write_text(CATENOID)
    return path


def build(proj: Path, *extra: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    res = run_cli("build", str(proj), *extra, cwd=proj.parent, env=env)
    assert res.returncode == 0, res.stderr
    return res


def read_obj(path: Path) -> tuple[np.ndarray, list[list[int]]]:
    verts, faces = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:]])
        elif line.startswith("f "):
            faces.append([int(x.split("/")[0]) - 1 for x in line.split()[1:]])
    return np.array(verts), faces


def test_build_writes_model_and_report(proj):
    build(proj)
    out = proj.parent / "build" / "catenoid"
    verts, faces = read_obj(out / "model" / "surface.obj")
    assert all(len(f) == 4 for f in faces) and len(faces) == 32 * 8
    # both rings lie exactly on their circles (R = 300 at z = +-150)
    ring = verts[np.isclose(np.abs(verts[:, 2]), 150.0)]
    assert len(ring) == 2 * 32
    assert np.allclose(np.hypot(ring[:, 0], ring[:, 1]), 300.0, atol=1e-9)
    import trimesh

    glb = trimesh.load(out / "model" / "surface.glb", force="mesh")
    assert len(glb.vertices) == len(verts) and len(glb.faces) == 2 * len(faces)
    report = json.loads((out / "report.json").read_text())
    v, e, f = len(verts), len({tuple(sorted(p)) for q in faces for p in zip(q, q[1:] + q[:1])}), len(faces)
    assert report["model"]["euler_characteristic"] == v - e + f == 0  # an annulus
    assert {"base_mesh", "subdivided", "relaxed", "model", "fabrication"} <= set(report["tasks"])
    assert {t["status"] for t in report["tasks"].values()} == {"ran"}
    assert all(t["key"].startswith("b2:") for t in report["tasks"].values())
    assert not [p for p in out.parent.glob(".catenoid.*") if p.is_dir()]  # no temp folders left


def test_rebuild_is_all_cached_and_identical(proj):
    build(proj)
    out = proj.parent / "build" / "catenoid"
    first = tree_bytes(out)
    res = build(proj)
    assert "0 ran" in res.stdout
    report = json.loads((out / "report.json").read_text())
    assert {t["status"] for t in report["tasks"].values()} == {"cached"}
    assert tree_bytes(out) == first


@pytest.mark.slow
def test_fresh_caches_hash_seeds_and_executors_give_identical_bytes(proj, tmp_path):
    proj.write_text(FULL)
    build(proj, "--cache", str(tmp_path / "c1"), "--out", str(tmp_path / "o1"), "--jobs", "1",
          env={"PYTHONHASHSEED": "1"})
    build(proj, "--cache", str(tmp_path / "c2"), "--out", str(tmp_path / "o2"), "--jobs", "2",
          env={"PYTHONHASHSEED": "2"})
    a, b = tree_bytes(tmp_path / "o1"), tree_bytes(tmp_path / "o2")
    assert a == b and {"model/surface.obj", "model/surface.glb", "guide/guide.pdf", "bom.csv"} <= set(a)
    assert any(k.endswith(".dxf") for k in a)
    pytest.importorskip("distributed")
    build(proj, "--cache", str(tmp_path / "c3"), "--out", str(tmp_path / "o3"), "--executor", "dask",
          "--jobs", "2")
    assert tree_bytes(tmp_path / "o3") == a


def test_two_simultaneous_builds_both_succeed(proj, tmp_path):
    env = {**os.environ}
    cmd = [sys.executable, "-m", "occa_build", "build", str(proj)]
    procs = [subprocess.Popen(cmd, cwd=proj.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], results
    build(proj, "--cache", str(tmp_path / "solo"), "--out", str(tmp_path / "solo-out"))
    assert tree_bytes(proj.parent / "build" / "catenoid") == tree_bytes(tmp_path / "solo-out")
    res = run_cli("cache", "verify", str(proj.parent / ".occa-cache"), cwd=proj.parent)
    assert res.returncode == 0 and "0 problem" in res.stdout


def test_cache_dir_from_flag_and_environment(proj, tmp_path):
    build(proj, env={"OCCA_BUILD_CACHE": str(tmp_path / "envcache")})
    assert (tmp_path / "envcache" / "ac").is_dir() and not (proj.parent / ".occa-cache").exists()
    build(proj, "--cache", str(tmp_path / "flagcache"), env={"OCCA_BUILD_CACHE": str(tmp_path / "envcache")})
    assert (tmp_path / "flagcache" / "ac").is_dir()


def test_explain_says_what_changed(proj):
    build(proj)
    res = run_cli("explain", str(proj), cwd=proj.parent)
    assert res.returncode == 0 and all(line.endswith(": cached") for line in res.stdout.splitlines())
    proj.write_text(CATENOID.replace("around = 32", "around = 24"))
    res = run_cli("explain", str(proj), cwd=proj.parent)
    lines = res.stdout.splitlines()
    assert lines[0] == "capture: cached"
    assert lines[1] == "base_mesh: will run: topology.around 32 -> 24"
    assert lines[2] == "subdivided: will run: upstream base_mesh will re-run"
    proj.write_text(CATENOID.replace("tolerance = 1e-6", "tolerance = 1e-7"))
    lines = run_cli("explain", str(proj), cwd=proj.parent).stdout.splitlines()
    assert lines[:3] == ["capture: cached", "base_mesh: cached", "subdivided: cached"]
    assert lines[3] == "relaxed: will run: relax.tolerance 1e-06 -> 1e-07"


def test_bad_project_exits_2_with_one_line(proj):
    proj.write_text(CATENOID.replace("width = 1000.0", "width = -3"))
    for cmd in ("build", "validate", "explain", "graph"):
        res = run_cli(cmd, str(proj), cwd=proj.parent)
        assert res.returncode == 2
        assert res.stderr.strip().splitlines() == [
            f"error: catenoid.toml:{CATENOID.splitlines().index('width = 1000.0') + 1}: sheet.width: "
            "expected a positive number, got -3"]
        assert "Traceback" not in res.stderr
    assert not (proj.parent / "build").exists()


def test_pvc_on_a_laser_stops_the_build_before_anything_is_built(proj):
    assert 'name = "PP"' in CATENOID and 'kind = "knife"' in CATENOID
    proj.write_text(CATENOID.replace('name = "PP"', 'name = "PVC"').replace('kind = "knife"', 'kind = "laser"'))
    res = run_cli("build", str(proj), cwd=proj.parent)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("error: catenoid.toml:") and "cutter.kind: PVC must not be laser cut" in line
    assert not (proj.parent / "build").exists() and not (proj.parent / ".occa-cache").exists()


def test_refuses_to_replace_a_folder_it_did_not_write(proj, tmp_path):
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    res = run_cli("build", str(proj), "--out", str(precious), cwd=proj.parent)
    assert res.returncode == 2 and "not a build folder" in res.stderr
    assert (precious / "thesis.tex").read_text() == "do not delete"


def test_cache_verify_detects_and_repairs_corruption(proj):
    build(proj)
    cache = proj.parent / ".occa-cache"
    blob = sorted((cache / "cas").glob("*/*"))[0]
    blob.chmod(0o644)
    blob.write_bytes(b"broken")
    res = run_cli("cache", "verify", str(cache), cwd=proj.parent)
    assert res.returncode == 1 and "does not match" in res.stdout
    res = run_cli("cache", "verify", "--repair", str(cache), cwd=proj.parent)
    assert res.returncode == 0
    res = build(proj)  # the repaired entry is rebuilt
    assert "1 ran" in res.stdout or "2 ran" in res.stdout
    assert run_cli("cache", "verify", str(cache), cwd=proj.parent).returncode == 0
    res = run_cli("cache", "gc", str(cache), cwd=proj.parent)
    assert res.returncode == 0 and "removed" in res.stdout


def test_schema_graph_and_help(proj):
    res = run_cli("schema", cwd=proj.parent)
    schema = json.loads(res.stdout)
    assert "sheet" in schema["properties"]
    res = run_cli("graph", "--dot", str(proj), cwd=proj.parent)
    assert res.stdout.startswith("digraph") and '"relaxed" -> "model"' in res.stdout
    res = run_cli("--help", cwd=proj.parent)
    assert res.returncode == 0 and "build" in res.stdout
    res = run_cli("build", str(proj), "--jobs", "0", cwd=proj.parent)
    assert res.returncode == 2 and "--jobs" in res.stderr
    res = run_cli("build", str(proj), cwd=proj.parent, env={"OCCA_BUILD_JOBS": "two"})
    assert res.returncode == 2 and res.stderr.strip() == "error: $OCCA_BUILD_JOBS: expected a positive number, got 'two'"
    assert not (proj.parent / "build").exists()


def test_default_jobs_follow_the_environment_then_the_cpus(monkeypatch):
    from occa_build.locations import MAX_DEFAULT_JOBS, default_jobs

    monkeypatch.setenv("OCCA_BUILD_JOBS", "3")
    assert default_jobs() == 3
    monkeypatch.delenv("OCCA_BUILD_JOBS")
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert default_jobs() == min(MAX_DEFAULT_JOBS, cpus)


def test_catenoid_rings_are_exact(proj):
    build(proj)
    verts, _ = read_obj(proj.parent / "build" / "catenoid" / "model" / "surface.obj")
    top = verts[verts[:, 2] == 150.0]
    angles = np.sort(np.mod(np.arctan2(top[:, 1], top[:, 0]), 2 * math.pi))
    assert np.allclose(np.diff(angles), 2 * math.pi / 32)


def test_relaxed_catenoid_matches_the_analytic_neck(proj):
    from scipy.optimize import brentq

    fine = CATENOID.replace("around = 32", "around = 64").replace("along = 8", "along = 32")
    proj.write_text(fine + "\n[rivets]\ndiameter = 2.0\nedge_clearance = 1.0\n")
    build(proj)
    verts, _ = read_obj(proj.parent / "build" / "catenoid" / "model" / "surface.obj")
    R, h = 300.0, 300.0
    a = brentq(lambda a: a * math.cosh(h / (2 * a)) - R, 0.5 * R, R)  # the stable (larger) root
    mid = verts[np.abs(verts[:, 2]) < 1e-9]
    assert len(mid) == 64
    neck = np.hypot(mid[:, 0], mid[:, 1]).mean()
    assert abs(neck - a) / a < 1e-3
    report = json.loads((proj.parent / "build" / "catenoid" / "report.json").read_text())
    area = math.pi * a * (h + a * math.sinh(h / a))
    assert abs(report["relax"]["area"] - area) / area < 1e-3
    assert report["relax"]["converged"] and report["relax"]["max_curvature"] < 1e-6
