"""The performance record: one command, prints tables and writes benchmarks/results.md.

    python benchmarks/run.py [--quick]

1. Occa: cold build, no-op rebuild, sheet-size-only rebuild (CLI, fresh cache).
2. Scale series: the Occa network repeated 1x, 4x, 10x side by side; seconds and peak traced
   memory per stage, and each stage's fitted growth exponent (log time over log quads).
3. Relaxation against libigl and nesting against its peers: the scripts beside this one
   (bench_relax.py, bench_nesting.py), run here unless --quick.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import occa_build  # noqa: F401  (first: pins the arithmetic before numpy loads, as the build does)
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent


def cli(*args: str, cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "occa_build", "-q", *args], cwd=cwd, check=True)
    return time.perf_counter() - t0


def occa_rebuilds(work: Path) -> list[tuple[str, float]]:
    """Cold, no-op and sheet-edit builds with the default job count, then a cold build with --jobs 1."""
    from occa_build.locations import default_jobs

    proj = work / "occa.toml"
    shutil.copy(ROOT / "projects" / "occa.toml", proj)
    jobs = default_jobs()
    rows = [(f"occa: cold build (default --jobs {jobs})", cli("build", str(proj), cwd=work))]
    rows.append(("occa: no-op rebuild", min(cli("build", str(proj), cwd=work) for _ in range(3))))
    proj.write_text(proj.read_text().replace("width = 1000.0", "width = 1100.0"))
    rows.append(("occa: sheet.width edit", cli("build", str(proj), cwd=work)))
    shutil.copy(ROOT / "projects" / "occa.toml", proj)
    rows.append(("occa: cold build, --jobs 1 (serial)",
                 cli("build", str(proj), "--jobs", "1", "--cache", str(work / "serial-cache"),
                     "--out", str(work / "serial-out"), cwd=work)))
    return rows


def repeated_occa(spec, copies: int):
    """The Occa line network repeated ``copies`` times on a grid, 6 m apart, as a pipe network."""
    from occa_build.geometry.topologies import occa_network

    t = spec.topology
    nodes, branches = occa_network(t.side, t.leg)
    side = int(np.ceil(np.sqrt(copies)))
    all_nodes, all_branches = [], []
    for k in range(copies):
        offset = np.array([6000.0 * (k % side), 6000.0 * (k // side), 0.0])
        base = sum(len(n) for n in all_nodes)
        all_nodes.append(nodes + offset)
        all_branches += [(a + base, b + base) for a, b in branches]
    topology = {"kind": "pipe-network", "nodes": np.concatenate(all_nodes).tolist(), "branches": all_branches,
                "radius": t.radius, "sides": t.sides, "segments": t.segments, "hoops": t.hoops}
    data = spec.model_dump(mode="json")
    data["topology"] = topology
    data["sheet"]["time_budget"] = 5.0 * copies
    data["outputs"]["guide_formats"] = ["html"]
    return type(spec).model_validate(data)


def stage_profile(spec) -> dict[str, tuple[float, float]]:
    """Seconds and peak traced MiB of every task up to the cut files, run in order in this process."""
    from occa_build import tasks
    from occa_build.engine.graph import SpecView

    outputs, out = {}, {}
    graph = tasks.graph().upto(["cutfiles", "model", "film_check"])
    for task in graph:
        extra = {"files": {}} if task.files else {}
        tracemalloc.start()
        t0 = time.perf_counter()
        outputs[task.name] = task.fn(SpecView(spec, task.reads), **{d: outputs[d] for d in task.deps}, **extra)
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        out[task.name] = (seconds, peak)
    return out


def scale_series(copies: tuple[int, ...]) -> tuple[list[str], dict[int, dict[str, tuple[float, float]]]]:
    from occa_build.load import load

    spec = load(ROOT / "projects" / "occa.toml").spec
    series = {}
    for k in copies:
        series[k] = stage_profile(repeated_occa(spec, k))
        print(f"  scale {k}x done", flush=True)
    return list(series[copies[0]]), series


def table(headers: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the peer benchmarks (libigl, nesting peers)")
    ap.add_argument("--copies", default="1,4,10", help="scale series, comma-separated copies of Occa")
    args = ap.parse_args()
    md = ["# Performance record", "", f"Machine: {subprocess.run(['nproc'], capture_output=True, text=True).stdout.strip()} "
          f"cores; Python {sys.version.split()[0]}. Regenerate with `python benchmarks/run.py`.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        rows = occa_rebuilds(Path(tmp))
    md += ["## Occa builds (CLI wall time)", "", table(["build", "seconds", "goal"], [
        [n, f"{s:.2f}", "< 20" if n.startswith("occa: cold build") else "< 0.5" if n == "occa: no-op rebuild" else ""]
        for n, s in rows]), ""]
    copies = tuple(int(c) for c in args.copies.split(","))
    stages, series = scale_series(copies)
    quads = {k: 1344 * k for k in copies}
    head = ["stage"] + [f"{k}x s" for k in copies] + [f"{k}x MiB" for k in copies] + ["exponent"]
    body = []
    for st in stages:
        secs = [series[k][st][0] for k in copies]
        mem = [series[k][st][1] for k in copies]
        usable = [(quads[k], s) for k, s in zip(copies, secs) if s > 0.02]
        expo = (f"{np.polyfit(np.log([q for q, _ in usable]), np.log([s for _, s in usable]), 1)[0]:.2f}"
                if len(usable) >= 2 else "-")
        body.append([st] + [f"{s:.2f}" for s in secs] + [f"{m:.0f}" for m in mem] + [expo])
    md += ["## Scale series (Occa network repeated; quads = 1,344 x copies)", "",
           "Seconds and peak traced memory per stage; the exponent is the slope of log seconds over log "
           "quads (1 = linear; n log n fits about 1.1 over this range). The copies are separate structures, "
           "so the assembly stages (one connected structure) are timed in the Occa build only. Nesting runs "
           "to its evaluation budget, set here to 5 s per copy. The copies' parts are congruent to the "
           "first copy's, and congruent parts share one search, so nesting grows with the copies; a set "
           "of all-different parts still costs parts x sheets per greedy pass.", "",
           table(head, body), ""]
    if not args.quick:
        for script in ("bench_relax.py", "bench_nesting.py"):
            res = subprocess.run([sys.executable, str(HERE / script)], capture_output=True, text=True)
            md += [f"## {script}", "", "```", res.stdout.strip() or res.stderr.strip()[-2000:], "```", ""]
    text = "\n".join(md) + "\n"
    (HERE / "results.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
