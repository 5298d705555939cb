"""Calibrate the nester's charges: what its placement searches cost in budget evaluations.

Usage:
    python benchmarks/calibrate_nesting.py [--projects occa gyroid ...] [--no-synthetic]

The nester's time budget is a deterministic count of evaluations (``EVALUATIONS_PER_SECOND``), so
the same project gives the same layout on every machine. What a skyline or raster search is
charged comes from what it did (``nest_skyline.WORK``, ``nest_raster.WORK``), priced per unit by
``SKYLINE_COST`` and ``RASTER_COST``. This script nests each colour of each part set within its
budget share, one at a time, times every search, fits the prices to those times (non-negative
least squares over the sets' totals) and prints, per set, the searches' seconds, what the present
prices charge for them and what the fitted ones would, then the colour's whole wall time against
its budget share. Run it on a quiet machine: the fit is only as steady as the machine's speed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import occa_build  # noqa: F401  (first: pins the arithmetic before numpy loads, as the build does)
import numpy as np
from scipy.optimize import nnls

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "fabrication"))

from occa_build.fabrication import nest_raster, nest_skyline, nesting  # noqa: E402
from occa_build.fabrication.nesting import SheetSpec, colour_budget, colours_of, nest_colour  # noqa: E402

PROJECTS = ("occa", "gyroid", "catenoid", "four-leg-node", "pipe-network", "six-leg-node")


class Meter:
    """Seconds and work counts of every skyline and raster search while installed."""

    def __init__(self) -> None:
        self.seconds = {"skyline": 0.0, "raster": 0.0}
        self.work = {"skyline": np.zeros(len(nest_skyline.WORK)), "raster": np.zeros(len(nest_raster.WORK))}

    def __enter__(self) -> "Meter":
        self._saved = (nest_skyline.SkylineSheet.best, nest_raster.RasterSheet.best)
        for kind, cls in (("skyline", nest_skyline.SkylineSheet), ("raster", nest_raster.RasterSheet)):
            setattr(cls, "best", self._timed(kind, getattr(cls, "best")))
        return self

    def __exit__(self, *exc: object) -> None:
        nest_skyline.SkylineSheet.best, nest_raster.RasterSheet.best = self._saved

    def _timed(self, kind: str, method):
        def best(sheet, *args, **kwargs):
            before = sheet.work.copy()
            t = time.perf_counter()
            out = method(sheet, *args, **kwargs)
            self.seconds[kind] += time.perf_counter() - t
            self.work[kind] += sheet.work - before
            return out
        return best


def part_sets(projects: list[str], synthetic: bool) -> list[tuple[str, list, SheetSpec]]:
    """(name, parts, sheet spec) for each project's real parts and the benchmark's synthetic sets."""
    from bench_nesting import H, MARGIN, W, project_parts

    from occa_build import tasks
    from occa_build.load import load

    out = []
    for name in projects:
        path = ROOT / "projects" / f"{name}.toml"
        p = load(path).spec
        out.append((name, project_parts(path), tasks._sheet_spec(p, tasks._material_cutter(p)[1])))
    if synthetic:
        from synthparts import arc_bands, occa_like

        out.append(("occa-like", occa_like(), SheetSpec(W, H, MARGIN, 5.0, 0.0, "free", 15.0, 20.0)))
        out.append(("arcs", arc_bands(), SheetSpec(W, H, MARGIN, 3.0, 0.0, "steps", 90.0, 20.0)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--projects", nargs="*", default=list(PROJECTS))
    ap.add_argument("--no-synthetic", action="store_true")
    a = ap.parse_args()
    rows = []
    for name, parts, spec in part_sets(a.projects, not a.no_synthetic):
        for colour in colours_of(parts):
            with Meter() as meter:
                t = time.perf_counter()
                result = nest_colour(parts, spec, colour)
                wall = time.perf_counter() - t
            rows.append((f"{name} {colour}", meter, wall, result.evaluations, colour_budget(parts, spec, colour)))
            print(f"  nested {name} {colour}: {len(result.sheets)} sheets in {wall:.1f} s", file=sys.stderr)
    per_second = nesting.EVALUATIONS_PER_SECOND
    fitted = {}
    for kind, now in (("skyline", nesting.SKYLINE_COST), ("raster", nesting.RASTER_COST)):
        work = np.array([m.work[kind] for _, m, *_ in rows])
        secs = np.array([m.seconds[kind] for _, m, *_ in rows])
        price, _ = nnls(work, secs * per_second)
        fitted[kind] = price
        names = nest_skyline.WORK if kind == "skyline" else nest_raster.WORK
        print(f"\n{kind} prices, budget evaluations per unit (1 evaluation = {1e3 / per_second:g} ms)")
        print(f"| {'unit':16s} | {'present':>10s} | {'fitted':>10s} |")
        print(f"|{'-' * 18}|{'-' * 12}|{'-' * 12}|")
        for unit, p, f in zip(names, now, price):
            print(f"| {unit:16s} | {p:10.3g} | {f:10.3g} |")
    print(f"\n| {'set, colour':24s} | skyline s | charged | fitted | raster s | charged | fitted "
          f"| wall s | budget s | spent s |")
    print(f"|{'-' * 26}|-----------|---------|--------|----------|---------|--------|--------|----------|---------|")
    for label, m, wall, spent, budget in rows:
        cells = []
        for kind, now in (("skyline", nesting.SKYLINE_COST), ("raster", nesting.RASTER_COST)):
            cells += [m.seconds[kind], m.work[kind] @ np.asarray(now) / per_second,
                      m.work[kind] @ fitted[kind] / per_second]
        print(f"| {label:24s} | {cells[0]:9.2f} | {cells[1]:7.2f} | {cells[2]:6.2f} | {cells[3]:8.2f} | "
              f"{cells[4]:7.2f} | {cells[5]:6.2f} | {wall:6.2f} | {budget / per_second:8.2f} | "
              f"{spent / per_second:7.2f} |")


if __name__ == "__main__":
    main()
