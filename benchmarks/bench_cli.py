"""Start-up and no-op rebuild times of occa-build, beside doit (a peer build tool) in the same run.

    python benchmarks/bench_cli.py [--runs N]

Prints a table of wall-clock medians. Goal: no-op rebuild of projects/catenoid.toml under 0.5 s
on the 2-core reference machine. doit (``pip install doit``) is timed on an equivalent
up-to-date two-task project; it is skipped if not installed.
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

DODO = '''
def task_base():
    return {"actions": ["echo base > base.txt"], "targets": ["base.txt"], "file_dep": ["spec.toml"]}

def task_model():
    return {"actions": ["cp base.txt model.txt"], "targets": ["model.txt"], "file_dep": ["base.txt"]}
'''


def timed(cmd: list[str], cwd: Path, runs: int) -> list[float]:
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        out.append(time.perf_counter() - t0)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    args = ap.parse_args()
    py = sys.executable
    rows: list[tuple[str, list[float]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copy(ROOT / "projects" / "catenoid.toml", work / "catenoid.toml")
        rows.append(("python -c pass (interpreter floor)", timed([py, "-c", "pass"], work, args.runs)))
        rows.append(("occa-build --help", timed([py, "-m", "occa_build", "--help"], work, args.runs)))
        build = [py, "-m", "occa_build", "-q", "build", "catenoid.toml"]
        t0 = time.perf_counter()
        subprocess.run(build, cwd=work, check=True)
        cold = time.perf_counter() - t0
        rows.append(("occa-build build (cold cache)", [cold]))
        rows.append(("occa-build build (no-op, all cached)", timed(build, work, args.runs)))
        if importlib.util.find_spec("doit"):
            dodo = work / "doit"
            dodo.mkdir()
            (dodo / "dodo.py").write_text(DODO)
            (dodo / "spec.toml").write_text("x = 1\n")
            subprocess.run([py, "-m", "doit"], cwd=dodo, check=True, stdout=subprocess.DEVNULL)
            rows.append(("doit --help (peer)", timed([py, "-m", "doit", "help"], dodo, args.runs)))
            rows.append(("doit (no-op, up to date) (peer)", timed([py, "-m", "doit"], dodo, args.runs)))
        else:
            print("doit not installed: peer rows skipped (pip install doit)")
    width = max(len(r[0]) for r in rows)
    print(f"{'command':<{width}}  {'median s':>9}  {'min s':>7}  runs")
    for name, ts in rows:
        print(f"{name:<{width}}  {statistics.median(ts):>9.3f}  {min(ts):>7.3f}  {len(ts)}")
    noop = statistics.median(dict(rows)["occa-build build (no-op, all cached)"])
    print(f"goal: no-op rebuild < 0.5 s: {'met' if noop < 0.5 else 'MISSED'} ({noop:.3f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
