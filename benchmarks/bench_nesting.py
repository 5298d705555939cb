"""Nesting benchmark: ours vs rectpack (boxes), python-libnest2d (NFP) and spyrrow (strip packing).

Usage:
    python benchmarks/bench_nesting.py [--project projects/occa.toml] [--set occa|arcs|both]
                                       [--parts FILE.json|FILE.npz]
                                       [--budget 20] [--more-budgets 40 ...] [--compaction 15 50 ...]
                                       [--peer-seconds 60 | --peer-evaluations N]
                                       [--no-peers]

Each set's table ends with the issue's goal checked for each of our rows: fewer sheets than every
multi-sheet peer, utilisation within 10 % of spyrrow's strip density, under 60 s on 2 cores.

A parts file holds a list of parts. JSON: ``[{"id", "colour", "outline": [[x, y], ...],
"holes": [[x, y], ...], "hole_diameter": [...], "engraving": [[[x, y], ...], ...]}, ...]``
(holes/engraving optional). NPZ: arrays ``ids`` and ``colours`` (strings) and, for part i,
``outline_i`` (N, 2) plus optional ``holes_i`` (H, 2) and ``hole_diameter_i`` (H,).
Peers that are not installed are skipped with a message.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

import occa_build  # noqa: F401  (first: pins the arithmetic before numpy loads, as the build does)
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "fabrication"))

from occa_build.fabrication.nesting import SheetSpec, nest  # noqa: E402
from occa_build.fabrication.parts import Part  # noqa: E402

W, H, MARGIN = 1000.0, 1600.0, 10.0
PEER_TIME_LIMIT = 24 * 3600  # s; with an evaluation budget, a limit never reached


def part_from_arrays(pid: str, colour: str, outline, holes=None, diam=None, engraving=()) -> Part:
    """A Part from plain arrays (holes and engraving optional)."""
    holes = np.zeros((0, 2)) if holes is None else np.asarray(holes, float).reshape(-1, 2)
    diam = np.full(len(holes), 4.1) if diam is None else np.asarray(diam, float).reshape(-1)
    return Part(pid, colour, np.asarray(outline, float), holes, diam, np.arange(len(holes)),
                tuple(np.asarray(e, float) for e in engraving))


def load_parts(path: Path) -> list[Part]:
    """Parts from a JSON or NPZ file (format in the module docstring)."""
    if path.suffix == ".npz":
        z = np.load(path, allow_pickle=False)
        return [part_from_arrays(str(pid), str(col), z[f"outline_{i}"], z.get(f"holes_{i}"),
                                 z.get(f"hole_diameter_{i}")) for i, (pid, col) in enumerate(zip(z["ids"], z["colours"]))]
    data = json.loads(path.read_text())
    return [part_from_arrays(d["id"], d["colour"], d["outline"], d.get("holes"), d.get("hole_diameter"),
                             d.get("engraving", ())) for d in data]


def project_parts(project: Path) -> list[Part]:
    """The real unrolled parts of a project: its graph built up to fabrication (cached in /tmp)."""
    from occa_build import tasks
    from occa_build.engine.run import build, load_output
    from occa_build.engine.store import Store
    from occa_build.fabrication.parts import unpack_parts
    from occa_build.load import load

    loaded = load(project)
    store = Store(Path("/tmp/occa-bench-cache"))
    graph = tasks.graph().upto(["fabrication"])
    result = build(graph, loaded.spec, store, inputs_root=loaded.folder)
    art = load_output(store, result, "fabrication")
    return unpack_parts(art.arrays, art.data)


def area(p: Part) -> float:
    """Unsigned outline area."""
    return abs(p.area())


def by_colour(parts: list[Part]) -> dict[str, list[Part]]:
    """Parts grouped by colour, inner first."""
    out: dict[str, list[Part]] = {}
    for p in sorted(parts, key=lambda p: p.colour != "inner"):
        out.setdefault(p.colour, []).append(p)
    return out


def _nest_one(args: tuple) -> object:
    from occa_build.fabrication.nesting import nest_colour

    parts, spec, colour = args
    return nest_colour(parts, spec, colour)


def run_ours(parts: list[Part], gap: float, rotation: str, step: float, budget: float, compaction: float = 0.0,
             jobs: int = 1) -> dict:
    """Our nester with the given rotation rule, time budget and compaction budget (evaluation budgets
    derived from them); with ``jobs`` 2, the colours are nested side by side, as the build does."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from occa_build.fabrication.nesting import merge

    spec = SheetSpec(W, H, MARGIN, gap, 0.0, rotation, step, budget, compaction=compaction)
    t = time.perf_counter()
    if jobs > 1:
        # forkserver, as the build: a fork after the peers have started threads can hang a worker
        with ProcessPoolExecutor(jobs, mp_context=mp.get_context("forkserver")) as ex:
            r = merge(ex.map(_nest_one, [(parts, spec, c) for c in by_colour(parts)]))
    else:
        r = nest(parts, spec)
    dt = time.perf_counter() - t
    split = {c: sum(s.colour == c for s in r.sheets) for c in by_colour(parts)}
    return dict(sheets=len(r.sheets), split=split, util=r.utilisation, seconds=dt, unplaced=len(r.unplaced),
                equiv=strip_equivalent(parts, r))


def strip_equivalent(parts: list[Part], result) -> float:
    """Density as if our sheets were one strip of usable width: full sheets plus the used depth of each last sheet."""
    from occa_build.fabrication.nesting import placed_parts

    placed = placed_parts(parts, result)
    ua, ub = W - 2 * MARGIN, H - 2 * MARGIN
    used = 0.0
    for colour in by_colour(parts):
        idx = [s.index for s in result.sheets if s.colour == colour]
        if not idx:
            continue
        top = max(float(p.outline[:, 0].max()) for p in placed[idx[-1]]) - MARGIN
        used += (len(idx) - 1) * ua * ub + top * ub
    return sum(map(area, parts)) / used


def min_rect(p: Part) -> tuple[float, float]:
    """Long and short side of the part's minimum-area rectangle."""
    from shapely import MultiPoint, minimum_rotated_rectangle

    c = np.asarray(minimum_rotated_rectangle(MultiPoint(p.outline)).exterior.coords)[:3]
    s = np.hypot(*np.diff(c, axis=0).T)
    return float(s.max()), float(s.min())


def run_rectpack(parts: list[Part], gap: float) -> dict | None:
    """rectpack MaxRectsBssf on each part's minimum-area rectangle (inflated by the gap)."""
    try:
        import rectpack
    except ImportError:
        print("  rectpack: not installed, skipped")
        return None
    t = time.perf_counter()
    total, split = 0, {}
    for colour, group in by_colour(parts).items():
        packer = rectpack.newPacker(mode=rectpack.PackingMode.Offline, bin_algo=rectpack.PackingBin.BFF,
                                    pack_algo=rectpack.MaxRectsBssf, rotation=True)
        uw, uh = W - 2 * MARGIN + gap, H - 2 * MARGIN + gap
        for i, p in enumerate(group):
            a, b = min_rect(p)
            if a + gap > max(uw, uh):
                continue
            packer.add_rect(int(np.ceil(b + gap)), int(np.ceil(a + gap)), rid=i)
        packer.add_bin(int(uw), int(uh), count=float("inf"))
        packer.pack()
        split[colour] = len(packer)
        total += len(packer)
    dt = time.perf_counter() - t
    return dict(sheets=total, split=split, util=sum(map(area, parts)) / (total * W * H), seconds=dt)


def run_libnest2d(parts: list[Part], gap: float, rotations: int) -> dict | None:
    """python-libnest2d NFP placer with first-fit selection, coordinates in 1/10 mm."""
    try:
        import pynest2d as n2d
    except ImportError:
        print("  python-libnest2d (pynest2d): not installed, skipped")
        return None
    s = 10.0
    t = time.perf_counter()
    total, split = 0, {}
    for colour, group in by_colour(parts).items():
        items = []
        for p in group:
            ring = np.round((p.outline - p.outline.mean(axis=0)) * s).astype(int)
            items.append(n2d.Item([n2d.Point(int(x), int(y)) for x, y in ring[::-1]]))
        cfg = n2d.NfpConfig()
        cfg.rotations = [2 * np.pi * k / rotations for k in range(rotations)]
        box = n2d.Box(int((W - 2 * MARGIN) * s), int((H - 2 * MARGIN) * s))
        bins = n2d.nest(items, box, int(round(gap * s)), cfg)
        split[colour] = bins
        total += bins
    dt = time.perf_counter() - t
    return dict(sheets=total, split=split, util=sum(map(area, parts)) / (total * W * H), seconds=dt)


def _spyrrow_orientations(p: Part, rotation: str, step: float) -> list[float] | None:
    """Orientations spyrrow may use. 'free' could be continuous, but a 5-degree grid plus both angles
    laying a part's long side along the strip gave spyrrow the denser strip on Occa's real parts
    (52.6 % against 52.0 % continuous, 30 s each), so free parts get that."""
    if rotation == "locked":
        return [0.0, 180.0]
    if rotation == "steps":
        return list(np.arange(0.0, 360.0, step))
    from occa_build.fabrication.nest_geometry import long_axis_angle

    along = -long_axis_angle(p.outline) % 360.0
    return sorted({round(a, 6) for a in [*np.arange(0.0, 360.0, 5.0), along, (along + 180.0) % 360.0]})


def run_spyrrow(parts: list[Part], gap: float, rotation: str, step: float, seconds: float,
                evaluations: int | None = None) -> dict | None:
    """spyrrow strip packing per colour: strip of usable sheet width, density = part area / strip area.
    Sparrow keeps its separation from the strip's walls too, where our sheets' margin is the only
    clearance at their edge, so its strip is wider by the separation on each side and the length it
    reports is counted less the same. Each colour gets half of ``seconds``, or, with ``evaluations``,
    that many sparrow evaluations and no time limit: the same strip on every machine."""
    try:
        import spyrrow
    except ImportError:
        print("  spyrrow: not installed, skipped")
        return None
    t = time.perf_counter()
    lengths, part_area = {}, 0.0
    per = max(1, int(round(seconds / max(1, len(by_colour(parts))))))
    for colour, group in by_colour(parts).items():
        items = [spyrrow.Item(p.id, [tuple(map(float, q)) for q in p.outline], demand=1,
                              allowed_orientations=_spyrrow_orientations(p, rotation, step)) for p in group]
        inst = spyrrow.StripPackingInstance(colour, W - 2 * MARGIN + 2 * gap, items)
        limit = dict(total_computation_time=per) if evaluations is None else \
            dict(total_computation_time=PEER_TIME_LIMIT, max_evaluations=int(evaluations))
        cfg = spyrrow.StripPackingConfig(min_items_separation=gap, seed=0, num_workers=2, **limit)
        sol = inst.solve(cfg)
        lengths[colour] = sol.width - 2 * gap
        part_area += sum(map(area, group))
    dt = time.perf_counter() - t
    strip_len = sum(lengths.values())
    return dict(sheets=None, split={c: round(v / (H - 2 * MARGIN), 2) for c, v in lengths.items()},
                util=part_area / (W * strip_len), equiv=part_area / ((W - 2 * MARGIN) * strip_len), seconds=dt,
                lengths=strip_len / (H - 2 * MARGIN),
                bound=int(sum(np.ceil(v / (H - 2 * MARGIN)) for v in lengths.values())))


GOAL_SECONDS = 60.0  # the goal: under a minute on 2 cores
GOAL_GAP = 0.10  # utilisation at most this far below spyrrow's strip density


def goal(label: str, ours: dict, peers: dict[str, dict | None]) -> str:
    """One of our rows against the goal: fewer sheets than every multi-sheet peer, utilisation within
    GOAL_GAP of spyrrow's strip density (the strict, mixed comparison: our whole sheets against its
    used strip), in under GOAL_SECONDS. The density part is a line in spyrrow's strip length, which
    the verdict prints: how close a verdict is shows there."""
    counted = {k: r["sheets"] for k, r in peers.items() if r is not None and r["sheets"] is not None}
    fewer = bool(counted) and all(ours["sheets"] < n for n in counted.values())
    rivals = ", ".join(f"{k} {n}" for k, n in counted.items())
    says = [f"{ours['sheets']} sheets, " + (f"{'' if fewer else 'NOT '}fewer than {rivals}" if counted
                                            else "no multi-sheet peer ran")]
    strip = peers.get("spyrrow")
    near = False
    if strip is not None:
        below = 1.0 - ours["util"] / strip["equiv"]
        near = below <= GOAL_GAP
        line = (1.0 - GOAL_GAP) * strip["lengths"] * strip["equiv"] / ours["util"]  # util / equiv grows with it
        says.append(f"utilisation {100 * ours['util']:.1f} % is {100 * abs(below):.1f} % "
                    f"{'below' if below >= 0 else 'above'} spyrrow's {100 * strip['equiv']:.1f} % strip density "
                    f"({'' if near else 'NOT '}within {100 * GOAL_GAP:g} %; with {ours['sheets']} sheets that holds "
                    f"while spyrrow's strips need at least {line:.2f} sheet lengths, and they needed "
                    f"{strip['lengths']:.2f})")
    else:
        says.append("spyrrow did not run")
    fast = ours["seconds"] < GOAL_SECONDS
    says.append(f"{ours['seconds']:.1f} s ({'' if fast else 'NOT '}under {GOAL_SECONDS:g} s)")
    return f"goal, {label}: {'MET' if fewer and near and fast else 'not met'}: " + "; ".join(says)


def bench(name: str, parts: list[Part], gap: float, rotation: str, step: float, budget: float,
          peer_seconds: float, peers: bool, compaction: Sequence[float] = (), peer_evaluations: int | None = None,
          more_budgets: Sequence[float] = ()) -> None:
    """Run every method on one part set and print a table, then each of our rows against the goal."""
    total = sum(map(area, parts))
    print(f"\n## {name}: {len(parts)} parts, spacing {gap:g} mm, rotation {rotation}"
          f"{'' if rotation != 'steps' else f' {step:g} deg'}, sheets {W:g} x {H:g} mm; "
          f"part area = {total / (W * H):.2f} sheets")
    rows = [(f"ours {b:g} s (raster + skyline), 2 jobs", run_ours(parts, gap, rotation, step, b, jobs=2))
            for b in (budget, *more_budgets)]
    for c in (c for c in compaction if c > 0):
        rows.append((f"ours {budget:g} s + {c:g} s sparrow compaction, 2 jobs",
                     run_ours(parts, gap, rotation, step, budget, c, jobs=2)))
    ours = len(rows)
    named: dict[str, dict | None] = {}
    if peers:
        n_rot = 4 if rotation != "free" else 8
        label = f"{peer_seconds:g} s" if peer_evaluations is None else f"{peer_evaluations:.3g} ev./colour"
        named["rectpack"] = run_rectpack(parts, gap)
        named["libnest2d"] = run_libnest2d(parts, gap, n_rot)
        named["spyrrow"] = run_spyrrow(parts, gap, rotation, step, peer_seconds, peer_evaluations)
        rows += [("rectpack MaxRectsBssf (boxes)", named["rectpack"]),
                 (f"python-libnest2d NFP ({n_rot} rot.)", named["libnest2d"]),
                 (f"spyrrow strip, {label}", named["spyrrow"])]
    print(f"| {'method':44s} | sheets | {'per colour':30s} | utilisation | strip density | seconds |")
    print(f"|{'-' * 46}|--------|{'-' * 32}|-------------|---------------|---------|")
    for label, r in rows:
        if r is None:
            continue
        sheets = f">={r['bound']}" if r["sheets"] is None else str(r["sheets"])
        equiv = f"{100 * r['equiv']:12.1f}%" if "equiv" in r else f"{'-':>13s}"
        print(f"| {label:44s} | {sheets:>6s} | {json.dumps(r['split']):30s} | {100 * r['util']:10.1f}% | {equiv} | "
              f"{r['seconds']:7.1f} |")
    print("utilisation = part area / (sheets x 1000 x 1600); strip density = part area / usable strip area "
          "(ours: full sheets + used depth of each colour's last sheet); spyrrow 'sheets' = ceil(strip length / "
          "1580) per colour, a lower bound for cutting its strip into sheets")
    for label, r in rows[:ours]:
        print(goal(label.split(",")[0], r, named))


def main() -> None:
    """Parse arguments and run the benchmark."""
    from synthparts import arc_bands, occa_like

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", choices=["occa", "arcs", "both", "none"], default="both",
                    help="synthetic sets to nest after the project's real parts")
    ap.add_argument("--project", type=Path, default=ROOT / "projects" / "occa.toml",
                    help="project whose real parts are nested (default projects/occa.toml; 'none' to skip)")
    ap.add_argument("--parts", type=Path, help="JSON or NPZ file of parts to nest instead of the synthetic sets")
    ap.add_argument("--budget", type=float, default=20.0, help="our time budget, s (deterministic evaluation budget)")
    ap.add_argument("--more-budgets", type=float, nargs="*", default=[40.0],
                    help="more time budgets, s, one plain row each after the first (default: 40 s, what the "
                         "plain stages can do in about the goal's half minute)")
    ap.add_argument("--compaction", type=float, nargs="*", default=[15.0, 50.0],
                    help="our sparrow compaction budgets, s, one row each after the plain row (default: 15 s, "
                         "the row that stays under the goal's minute on a slow machine, and 50 s, the fewest "
                         "sheets for the time)")
    peer = ap.add_mutually_exclusive_group()
    peer.add_argument("--peer-seconds", type=float, default=GOAL_SECONDS,
                      help="spyrrow time budget, s (half per colour; default the goal's minute)")
    peer.add_argument("--peer-evaluations", type=float, default=None,
                      help="spyrrow budget of evaluations per colour instead of time: its strip is then the "
                           "same on every machine (the README gives its density at several budgets)")
    ap.add_argument("--spacing", type=float, default=None)
    ap.add_argument("--rotation", choices=["free", "steps", "locked"], default=None)
    ap.add_argument("--step", type=float, default=None)
    ap.add_argument("--no-peers", action="store_true")
    a = ap.parse_args()
    common = dict(budget=a.budget, more_budgets=a.more_budgets, peer_seconds=a.peer_seconds, peers=not a.no_peers,
                  compaction=a.compaction,
                  peer_evaluations=None if a.peer_evaluations is None else int(a.peer_evaluations))
    if a.parts:
        bench(a.parts.name, load_parts(a.parts), a.spacing or 5.0, a.rotation or "free", a.step or 15.0, **common)
        return
    if str(a.project) != "none":
        bench(f"real parts of {a.project.name}", project_parts(a.project), a.spacing or 5.0, a.rotation or "free",
              a.step or 15.0, **common)
    if a.set in ("occa", "both"):
        bench("Occa-like (84 rings + 112 open strips)", occa_like(), a.spacing or 5.0, a.rotation or "free",
              a.step or 15.0, **common)
    if a.set in ("arcs", "both"):
        bench("curved arcs (research set)", arc_bands(), a.spacing or 3.0, a.rotation or "steps", a.step or 90.0,
              **common)


if __name__ == "__main__":
    main()
