"""Up-to-date stamps: a no-op build answered from file metadata, before any heavy import.

After a successful build the driver records what the build folder was made from: the project
file's bytes (hashed), every input file's size and mtime, a fingerprint of the installed code
(this package's files and the distributions on ``sys.path``), every output file's size and
mtime, and the cache entries behind them. When all of that still holds, the next ``build`` of
the same invocation has nothing to do; like ``make`` it trusts sizes and mtimes, and any doubt
(a missing stamp, a changed byte of the project, a touched output, a cache entry gone) falls
back to the full build, which checks every key. Stdlib only, so the check runs in milliseconds.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

VERSION = 1
PACKAGES = ("occa_build", "occa_build.templates")  # templates live outside the package folder


def _stat(path: Path) -> list[int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def code_fingerprint() -> str:
    """The installed code: this package's files (size, mtime) and every distribution on sys.path."""
    from importlib.util import find_spec

    rows: list[str] = [sys.version, sys.executable]
    for package in PACKAGES:
        spec = find_spec(package)
        for top in (spec.submodule_search_locations or []) if spec else []:
            for root, dirs, files in os.walk(top):
                dirs[:] = sorted(d for d in dirs if d != "__pycache__")
                for name in sorted(files):
                    if not name.endswith((".pyc", ".pyo")):
                        p = Path(root) / name
                        rows.append(f"{package} {p.relative_to(top)} {_stat(p)}")
    for entry in sys.path:
        try:
            names = sorted(n for n in os.listdir(entry or ".") if n.endswith((".dist-info", ".egg-info", ".pth")))
        except OSError:
            continue
        rows.append(f"{entry}: {' '.join(names)}")
    return _sha("\n".join(rows).encode())


def invocation(project: Path, out: Path | None, cache: Path, allow_outside: bool) -> str:
    """What names one build: the project, where it writes, which cache, from which folder."""
    parts = [str(project.resolve()), str(Path.cwd().resolve()), str(out.absolute()) if out else "",
             str(cache.absolute()), str(bool(allow_outside))]
    return _sha("\0".join(parts).encode())[:32]


def _path(cache: Path, key: str) -> Path:
    return cache / "stamps" / f"{key}.json"


def _tree(out: Path) -> dict[str, list[int]] | None:
    tree: dict[str, list[int]] = {}
    for root, dirs, files in os.walk(out):
        dirs.sort()
        for name in files:
            p = Path(root) / name
            st = _stat(p)
            if st is None:
                return None
            tree[p.relative_to(out).as_posix()] = st
    return tree


def _write(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(data, sort_keys=True))
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def record(cache: Path, key: str, project: Path, inputs: list[Path], out: Path, actions: list[Path],
           blobs: list[Path], summary: dict[str, Any], noop_report: bytes) -> None:
    """Write the stamp of a build that just finished (atomically; a failure only costs speed).

    Action entries are checked by size only (a cache hit touches them), blobs by size and mtime.
    """
    entries = {str(p): [st[0], None] for p in actions if (st := _stat(p))}
    entries.update({str(p): _stat(p) for p in blobs})
    _write(_path(cache, key), {
        "version": VERSION, "project": _sha(project.read_bytes()), "code": code_fingerprint(),
        "inputs": {str(p): _stat(p) for p in inputs}, "out": str(out.absolute()), "tree": _tree(out),
        "cache": entries, "summary": summary, "noop_report": noop_report.decode(),
    })


def up_to_date(cache: Path, key: str, project: Path) -> dict[str, Any] | None:
    """The stamp's summary if nothing it records has changed, else None.

    A fresh stamp whose build folder still holds a first build's report is given the report a
    no-op build writes (every task cached), and the stamp is updated to match.
    """
    try:
        data = json.loads(_path(cache, key).read_text())
        if data.get("version") != VERSION or data["project"] != _sha(project.read_bytes()):
            return None
    except (OSError, ValueError, KeyError):
        return None
    out = Path(data["out"])
    if any(_stat(Path(p)) != st for p, st in data["inputs"].items()):
        return None
    for p, st in data["cache"].items():
        now = _stat(Path(p))
        if st is None or now is None or now[0] != st[0] or (st[1] is not None and now[1] != st[1]):
            return None
    if _tree(out) != data["tree"] or data["code"] != code_fingerprint():
        return None
    report = out / "report.json"
    noop = data["noop_report"].encode()
    tmp = out / f".report.json.{os.getpid()}.tmp"
    try:
        stale = report.read_bytes() != noop
        if stale:
            tmp.write_bytes(noop)
            os.replace(tmp, report)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        return None
    if stale:
        data["tree"]["report.json"] = _stat(report)
        _write(_path(cache, key), data)
    for p, st in data["cache"].items():
        if st[1] is None:  # an action entry: mark it used now, as a cache hit does (gc keeps it)
            with contextlib.suppress(OSError):
                os.utime(p)
    return data["summary"]
