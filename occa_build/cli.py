"""``occa-build``: the command line. Thin: it parses flags and calls the driver and engine."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from occa_build import __version__
from occa_build.errors import UserError
from occa_build.locations import CACHE_ENV, cache_dir


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="occa-build",
        description="Build minimal-surface strip installations from one TOML project file.",
    )
    ap.add_argument("--version", action="version", version=f"occa-build {__version__}")
    ap.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    ap.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def project_cmd(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("project", type=Path, help="project file (.toml)")
        p.add_argument("--allow-outside", action="store_true",
                       help="let paths in the project file point outside its folder")
        return p

    def cache_flag(p: argparse.ArgumentParser) -> None:
        p.add_argument("--cache", metavar="DIR", help="cache folder (default: $OCCA_BUILD_CACHE, "
                       "else .occa-cache/ beside the project file)")

    def run_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("--jobs", "-j", type=int, metavar="N",
                       help="run independent tasks in N processes (default: $OCCA_BUILD_JOBS, else the CPUs "
                            "available, at most 8; 1 runs them one by one in this process)")
        p.add_argument("--executor", choices=("local", "dask"), default="local",
                       help="'local' (serial, or a process pool with --jobs) or 'dask' (pip install 'occa-build[dask]')")
        p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="with --executor dask: an existing Dask scheduler (the cache folder must be shared)")
        p.add_argument("--workers", type=int, metavar="N",
                       help="with --executor dask and no --scheduler: start a local cluster of N workers "
                            "(default: --jobs)")

    b = project_cmd("build", "build every output of a project")
    b.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: build/<project name>/)")
    cache_flag(b)
    run_flags(b)

    sw = project_cmd("sweep", "build every variant of the project's [sweep] table and compare them")
    sw.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: build/<project name>-sweep/)")
    cache_flag(sw)
    run_flags(sw)

    cap = sub.add_parser(
        "capture", help="measure boundary rings from photos of the rig, or print the ChArUco board",
        description="`occa-build capture PHOTO... --project FILE --out rings.toml` measures the rings "
        "(nominal rings and board from the project's [capture] table); `occa-build capture board "
        "[--project FILE] --out board.pdf` writes the board to print (PDF or PNG, true scale); "
        "`occa-build capture calibrate PHOTO... [--project FILE] --out camera.json` computes the camera "
        "intrinsics from several views of the board (tilt and turn it between photos).")
    cap.add_argument("photos", nargs="+", metavar="PHOTO",
                     help="photos; or 'board'; or 'calibrate' followed by photos of the board")
    cap.add_argument("--project", type=Path, metavar="FILE", help="project file with [capture] settings")
    cap.add_argument("--out", type=Path, metavar="FILE", help="rings.toml (default) or board.pdf / board.png")
    cap.add_argument("--calibration", type=Path, metavar="FILE", help="saved camera calibration (JSON)")

    project_cmd("validate", "check a project file and print a summary")

    g = project_cmd("graph", "print the task graph")
    g.add_argument("--dot", action="store_true", help="Graphviz DOT instead of text")

    e = project_cmd("explain", "for each task: cached, or why it will run")
    cache_flag(e)

    sub.add_parser("schema", help="print the JSON Schema of project files",
                   description="Print the JSON Schema of project files (for editor completion).")

    c = sub.add_parser("cache", help="inspect and maintain a cache folder")
    csub = c.add_subparsers(dest="cache_command", required=True, metavar="ACTION")
    v = csub.add_parser("verify", help="re-hash every entry; --repair quarantines bad ones")
    v.add_argument("--repair", action="store_true")
    gc = csub.add_parser("gc", help="drop unused entries and orphaned blobs")
    gc.add_argument("--max-age", type=float, default=30.0, metavar="DAYS",
                    help="keep entries used within DAYS (default 30) and each project's last build")
    for p in (v, gc):
        p.add_argument("cache", type=Path, metavar="DIR", nargs="?", help="cache folder (default: $OCCA_BUILD_CACHE "
                       "or ./.occa-cache)")
    return ap


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text)


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def cmd_build(args: argparse.Namespace) -> int:
    import time

    from occa_build.engine import stamp

    t0 = time.perf_counter()
    jobs = _jobs(args)
    cache = cache_dir(args.project, args.cache)
    key = stamp.invocation(args.project, args.out, cache, args.allow_outside)
    hit = stamp.up_to_date(cache, key, args.project)
    if hit:
        _say(args, f"built {hit['out']} ({hit['files']} files): 0 ran, {hit['tasks']} cached, "
                   f"{time.perf_counter() - t0:.2f} s (up to date)")
        return 0
    from occa_build import driver, tasks
    from occa_build.engine.store import Store
    from occa_build.load import load

    loaded = load(args.project, args.allow_outside)
    graph = tasks.graph()
    store = Store(cache, warn=_warn)
    out = args.out or driver.default_out(loaded)
    with _progress(args, graph) as on_event:
        built = driver.build_project(loaded, graph, store, out, jobs=jobs, on_event=on_event,
                                     executor=args.executor, scheduler=args.scheduler, stamp_key=key)
    ran = built.result.ran()
    _say(args, f"built {built.out} ({built.files} files): {len(ran)} ran, "
               f"{len(built.result.records) - len(ran)} cached, {built.seconds:.2f} s")
    return 0


def _jobs(args: argparse.Namespace) -> int:
    """Worker count for the executor; one-line errors for flags that do not go together."""
    if args.jobs is None:
        from occa_build.locations import default_jobs

        args.jobs = default_jobs()
    if args.jobs < 1:
        raise UserError(f"--jobs: expected a positive number, got {args.jobs}")
    if args.scheduler and args.executor != "dask":
        raise UserError("--scheduler needs --executor dask")
    if args.workers is not None:
        if args.executor != "dask" or args.scheduler:
            raise UserError("--workers starts a local Dask cluster: it needs --executor dask and no --scheduler")
        if args.workers < 1:
            raise UserError(f"--workers: expected a positive number, got {args.workers}")
        return args.workers
    return args.jobs


def cmd_sweep(args: argparse.Namespace) -> int:
    from occa_build import driver, tasks
    from occa_build.engine.store import Store
    from occa_build.load import load

    jobs = _jobs(args)
    loaded = load(args.project, args.allow_outside)
    graph = tasks.graph()
    store = Store(cache_dir(loaded.path, args.cache), warn=_warn)
    out = args.out or Path("build") / f"{driver.safe_name(loaded.spec.project.name)}-sweep"
    with _progress(args, graph) as on_event:
        swept = driver.sweep_project(loaded, graph, store, out, jobs=jobs, on_event=on_event,
                                     executor=args.executor, scheduler=args.scheduler)
    ran = sum(len(r.ran()) for r in swept.results.values())
    _say(args, f"swept {swept.variants} variants into {swept.out}: {ran} tasks ran, {swept.seconds:.2f} s")
    return 0


class _progress:
    """A rich progress bar while tasks run, when stderr is a terminal and not --quiet."""

    def __init__(self, args: argparse.Namespace, graph: Any):
        self.enabled = not args.quiet and sys.stderr.isatty()
        self.total = len(graph.order)
        self.bar: Any = None

    def __enter__(self):
        if not self.enabled:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TimeElapsedColumn(), console=Console(stderr=True), transient=True)
        self.bar.start()
        self.task = self.bar.add_task("building", total=self.total)

        def on_event(kind: str, name: str, info: dict[str, Any]) -> None:
            if kind == "start":
                self.bar.update(self.task, description=f"running {name}")
            elif kind == "progress":
                self.bar.update(self.task, description=f"running {name}: {info['message']} "
                                                       f"({100 * info['fraction']:.0f} %)")
            elif kind == "done":
                self.bar.advance(self.task)
        return on_event

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.bar.stop()


def _atomic_write(path: Path, data: bytes) -> None:
    import os
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cmd_capture(args: argparse.Namespace) -> int:
    from occa_build import tasks
    from occa_build.load import load
    from occa_build.spec import Project

    spec = load(args.project).spec if args.project else Project()
    from occa_build.capture import CaptureError, board_pdf, board_png

    if args.photos == ["board"]:
        out = args.out or Path("board.pdf")
        kind = out.suffix.lower()
        if kind not in (".pdf", ".png"):
            raise UserError(f"--out {out}: the board is written as .pdf or .png")
        board = tasks.board_spec(spec.capture.board)
        try:
            _atomic_write(out, board_pdf(board) if kind == ".pdf" else board_png(board))
        except CaptureError as exc:
            raise UserError(str(exc)) from None
        _say(args, f"wrote {out}: {board.squares_x} x {board.squares_y} squares of {board.square_mm:g} mm; "
                   f"print at 100 % and measure one square")
        return 0
    from occa_build.capture import calibrate, capture, load_calibration, load_image, rings_toml

    if args.photos[0] == "calibrate":
        out = args.out or Path("camera.json")
        try:
            images = []
            for path in args.photos[1:]:
                try:
                    data = Path(path).read_bytes()
                except OSError as exc:
                    raise UserError(f"{path}: cannot read: {exc.strerror}") from None
                images.append((path, load_image(data, spec.limits.max_image_pixels, path)))
            calib = calibrate(images, tasks.board_spec(spec.capture.board))
        except CaptureError as exc:
            raise UserError(str(exc)) from None
        _atomic_write(out, calib.to_json().encode())
        _say(args, f"wrote {out}: focal length {calib.K[0][0]:.1f} px, reprojection error {calib.rms:.3f} px "
                   f"from {len(images)} views; use it as [capture] calibration = \"{out.name}\"")
        return 0
    if not spec.capture.rings:
        raise UserError("capture: give --project FILE with [[capture.rings]] (approximate radius and centre "
                        "of each ring in the board frame)")
    photos = []
    for path in args.photos:
        try:
            photos.append((str(path), Path(path).read_bytes()))
        except OSError as exc:
            raise UserError(f"{path}: cannot read: {exc.strerror}") from None
    calib = None
    if args.calibration:
        try:
            calib = load_calibration(args.calibration.read_text(), str(args.calibration))
        except (OSError, CaptureError, ValueError) as exc:
            raise UserError(f"{args.calibration}: {exc}") from None
    try:
        result = capture(photos, tasks.board_spec(spec.capture.board), tasks.nominal_rings(spec.capture.rings),
                         calib, spec.limits.max_image_pixels, spec.capture.check_film)
    except CaptureError as exc:
        raise UserError(str(exc)) from None
    out = args.out or Path("rings.toml")
    for frame in result.frames:
        _atomic_write(out.with_name(f"{out.stem}-{Path(frame.name).stem}-overlay.png"), frame.overlay_png)
    _atomic_write(out, rings_toml(result, frame="rig").encode())
    for r in result.rings:
        _say(args, f"ring {r.index}: radius {r.radius:.3f} ± {r.radius_sigma:.3f} mm ({r.method})")
    for sep in result.separations:
        _say(args, f"rings {sep.rings[0]}-{sep.rings[1]}: {sep.distance:.3f} ± {sep.sigma:.3f} mm apart")
    if result.film is not None and result.film.measured:
        _say(args, f"film neck: {result.film.neck_radius:.2f} ± {result.film.neck_sigma:.2f} mm "
                   f"(catenoid: {result.film.expected_neck:.2f} mm)")
    flagged = [f for f in result.frames if f.flags]
    for f in flagged:
        print(f"warning: {f.name}: {', '.join(f.flags)}", file=sys.stderr)
    _say(args, f"wrote {out}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from occa_build.load import load

    spec = load(args.project, args.allow_outside).spec
    t = spec.topology
    _say(args, f"{args.project}: ok (project {spec.project.name!r}, topology {t.kind}, "
               f"{t.base_faces():,} base quads, sheet {spec.sheet.width:g} x {spec.sheet.height:g} mm, "
               f"{spec.material.name} {spec.material.thickness:g} mm on a {spec.cutter.kind})")
    return 0


def cmd_graph(args: argparse.Namespace) -> int:
    from occa_build import tasks
    from occa_build.load import load

    load(args.project, args.allow_outside)
    graph = tasks.graph()
    if args.dot:
        lines = ["digraph occa_build {", "  rankdir=LR;", "  node [shape=box];"]
        for t in graph:
            label = f"{t.name}\\nv{t.version}" + (f"\\n{', '.join(t.reads)}" if t.reads else "")
            lines.append(f'  "{t.name}" [label="{label}"];')
            lines += [f'  "{d}" -> "{t.name}";' for d in sorted(t.deps)]
        print("\n".join(lines + ["}"]))
        return 0
    for t in graph:
        print(f"{t.name} (v{t.version}): {t.doc}")
        if t.deps:
            print(f"    after: {', '.join(sorted(t.deps))}")
        if t.reads:
            print(f"    reads: {', '.join(t.reads)}")
    return 0


def cmd_explain(args: argparse.Namespace) -> int:
    from occa_build import driver, tasks
    from occa_build.engine.explain import explain
    from occa_build.engine.store import Store
    from occa_build.load import load

    loaded = load(args.project, args.allow_outside)
    store = Store(cache_dir(loaded.path, args.cache), warn=_warn)
    for ex in explain(tasks.graph(), loaded.spec, store, driver.scope_of(loaded.path), loaded.folder):
        if ex.status == "cached":
            print(f"{ex.name}: cached")
        else:
            print(f"{ex.name}: {ex.status}: {'; '.join(ex.reasons)}")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    import json

    from occa_build.spec import Project

    print(json.dumps(Project.model_json_schema(), indent=2, sort_keys=True, ensure_ascii=False))
    return 0


def cmd_cache(args: argparse.Namespace) -> int:
    import os

    from occa_build.engine.store import Store

    root = args.cache or Path(os.environ.get(CACHE_ENV) or ".occa-cache")
    if not root.is_dir():
        raise UserError(f"{root}: no such cache folder")
    store = Store(root, warn=_warn)
    if args.cache_command == "verify":
        problems = store.verify(repair=args.repair)
        for p in problems:
            print(p)
        state = "repaired" if args.repair and problems else ("bad" if problems else "ok")
        _say(args, f"{root}: {len(problems)} problem(s), {state}")
        return 1 if problems and not args.repair else 0
    removed = store.gc(max_age_days=args.max_age)
    _say(args, f"{root}: removed {removed['entries']} entries, {removed['blobs']} blobs, "
               f"{removed['temp']} temp files, {removed['quarantine']} quarantined")
    return 0


COMMANDS = {"build": cmd_build, "sweep": cmd_sweep, "capture": cmd_capture, "validate": cmd_validate, "graph": cmd_graph, "explain": cmd_explain,
            "schema": cmd_schema, "cache": cmd_cache}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted: the cache and the previous build folder are intact", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place internal errors are reported
        from occa_build.engine.outputs import NotABuildFolder
        from occa_build.engine.run import TaskFailed

        cause = exc.cause if isinstance(exc, TaskFailed) else exc
        if isinstance(cause, UserError):
            print(f"error: {args.project.name}: {exc.task}: {cause}", file=sys.stderr)
            return 2
        from occa_build.engine.graph import InputMissing

        if isinstance(exc, InputMissing):
            print(f"error: {args.project.name}: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, NotABuildFolder):
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if args.debug:
            raise
        where = f" in task {exc.task}" if isinstance(exc, TaskFailed) else ""
        print(f"internal error{where}: {type(cause).__name__}: {cause} (run with --debug for a traceback)",
              file=sys.stderr)
        return 1
