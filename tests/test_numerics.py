"""The arithmetic is pinned to the x86-64-v2 baseline, so a build gives the same bytes on every
x86-64 CPU: checked by asking OpenBLAS, numpy and OpenCV which kernels they run, and by building
the examples under environments that stand for two different machines."""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_cli, tree_bytes

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                                reason="the pinning applies to x86-64")

PROBE = """
import ctypes, json, sys
{first}
import numpy, scipy.linalg  # numpy's OpenBLAS and scipy's own
libs = sorted({{l.split()[-1] for l in open("/proc/self/maps") if "openblas" in l.lower() and ".so" in l}})
cores, threads = [], []
for path in libs:
    lib = ctypes.CDLL(path)
    for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename"):
        get = getattr(lib, name, None)
        if get is not None:
            get.restype = ctypes.c_char_p
            cores.append(get().decode())
            threads.append(getattr(lib, name.replace("corename", "num_threads"))())
            break
found = numpy.__config__.CONFIG["SIMD Extensions"].get("found", [])  # dispatched levels in effect
from occa_build import numerics
from occa_build.opencv import cv2
print(json.dumps({{"cores": cores, "threads": threads, "dispatch": list(found),
                  "signature": numerics.signature(), "opencv": cv2.getCPUFeaturesLine(), "ipp": cv2.ipp.useIPP()}}))
"""

# two machines: one with AVX2 and FMA kernels, two BLAS threads and IPP's AVX2 code, one without AVX2 or IPP
HOSTS = ({"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "2", "NPY_DISABLE_CPU_FEATURES": "",
          "OPENCV_CPU_DISABLE": "", "OPENCV_IPP": "avx2"},
         {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "1", "NPY_DISABLE_CPU_FEATURES": "X86_V3",
          "OPENCV_CPU_DISABLE": "AVX2", "OPENCV_IPP": "disabled"})
V2 = {"SSE", "SSE2", "SSE3", "SSSE3", "SSE4.1", "SSE4.2", "POPCNT"}  # OpenCV's names of x86-64-v2's features


def numerics_env() -> dict[str, str]:
    from occa_build import numerics

    return numerics.wanted()


def probe(first: str, env: dict[str, str] | None = None) -> dict:
    if not Path("/proc/self/maps").exists():
        pytest.skip("needs /proc to find the loaded OpenBLAS")
    res = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], capture_output=True, text=True,
                         env={**os.environ, **(env or {})}, timeout=120)
    assert res.returncode == 0, res.stderr
    return {**json.loads(res.stdout), "stderr": res.stderr}


def opencv_above_v2(line: str) -> dict[str, bool]:
    """OpenCV's features above x86-64-v2 in its features line, each with whether it is in use."""
    names = (t.lstrip("*") for t in line.split())
    return {n.rstrip("?"): not n.endswith("?") for n in names if n.rstrip("?") not in V2}


@pytest.mark.parametrize("host", HOSTS)
def test_import_pins_blas_numpy_and_opencv_kernels(host):
    got = probe("import occa_build", host)
    assert got["cores"] and set(got["cores"]) == {"Nehalem"} and set(got["threads"]) == {1}
    assert got["dispatch"] == [] and got["signature"] == "x86-64-v2"
    above = opencv_above_v2(got["opencv"])
    assert "AVX2" in above and not any(above.values()), got["opencv"]
    assert got["ipp"] and "OPENCV" not in got["stderr"], got["stderr"]  # IPP at its SSE 4.2 code, no notices


def test_numpy_loaded_first_is_not_pinned_and_says_so():
    got = probe("", {"OPENBLAS_CORETYPE": "", "NPY_DISABLE_CPU_FEATURES": "", "OPENBLAS_NUM_THREADS": "",
                     "OPENCV_CPU_DISABLE": ""})
    assert got["signature"].startswith("native-")
    if got["dispatch"]:  # a CPU above the baseline runs its own, different kernels
        assert got["cores"] and "Nehalem" not in got["cores"]
        assert any(opencv_above_v2(got["opencv"]).values()), got["opencv"]


def test_opt_out_keeps_the_cpu_kernels_and_a_late_process_passes_that_on():
    got = probe("import occa_build", {"OCCA_BUILD_NUMERICS": "native", "OPENBLAS_CORETYPE": "",
                                      "NPY_DISABLE_CPU_FEATURES": "", "OPENBLAS_NUM_THREADS": ""})
    assert got["signature"].startswith("native-")
    child = "import subprocess, sys; print(subprocess.run([sys.executable, '-c', 'import occa_build; " \
            "from occa_build import numerics; print(numerics.signature())'], capture_output=True, text=True).stdout)"
    clean = {k: v for k, v in os.environ.items() if k not in (*numerics_env(), "OCCA_BUILD_NUMERICS")}
    res = subprocess.run([sys.executable, "-c", f"import numpy, occa_build; {child}"], capture_output=True, text=True,
                         env=clean, timeout=120)
    assert res.stdout.strip().startswith("native-"), res.stderr


def test_a_task_never_runs_with_other_arithmetic_than_its_key_records(tmp_path):
    from occa_build import numerics
    from occa_build.engine.graph import Task, action_key, manifest
    from occa_build.engine.run import TaskFailed, execute

    ran = []
    task = Task("t", lambda spec: ran.append(1), version=1)
    man = {**manifest(task, {}, {}), "numerics": "native-x86_64"}
    with pytest.raises(TaskFailed) as exc:
        execute(str(tmp_path), task, {}, action_key(man), man, {})
    assert isinstance(exc.value.cause, numerics.ArithmeticMismatch) and "x86-64-v2" in str(exc.value) and not ran


@pytest.mark.slow
@pytest.mark.parametrize("name", ["catenoid", "catenoid-from-photo"])
def test_two_machines_build_the_same_bytes(tmp_path, name):
    proj = tmp_path / f"{name}.toml"
    proj.write_text((ROOT / "projects" / f"{name}.toml").read_text())
    shutil.copytree(ROOT / "projects" / "photos", tmp_path / "photos")
    trees = []
    for k, host in enumerate(HOSTS):
        res = run_cli("build", str(proj), "--cache", str(tmp_path / f"c{k}"), "--out", str(tmp_path / f"o{k}"),
                      cwd=tmp_path, env=host)
        assert res.returncode == 0 and "OPENCV" not in res.stderr, res.stderr
        trees.append(tree_bytes(tmp_path / f"o{k}"))
    assert trees[0] == trees[1] and any(k.endswith(".dxf") for k in trees[0])
    report = json.loads(trees[0]["report.json"])
    assert report["sheets"] >= 1 and (name == "catenoid" or len(report["capture"]["rings"]) == 2)
