"""Writing a build folder atomically: fill a temp folder beside it, then swap it in."""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import uuid
from collections.abc import Mapping
from pathlib import Path

from occa_build.engine.artifact import check_relative_path

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths with renameat2(RENAME_EXCHANGE) where the OS has it."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clean_stale(out: Path) -> None:
    """Remove temp folders left by builds that died (their process is gone)."""
    for p in out.parent.glob(f".{out.name}.*-*"):
        with contextlib.suppress(ValueError, IndexError):
            pid = int(p.name.rsplit(".", 1)[1].split("-")[1])
            if not _pid_alive(pid):
                shutil.rmtree(p, ignore_errors=True)


class NotABuildFolder(ValueError):
    """The output path holds something a build did not write; it is never replaced."""


def write_tree(out: Path, files: Mapping[str, bytes], marker: str = "report.json") -> None:
    """Make ``out`` hold exactly ``files``; readers see the old tree or the new, never a mix.

    An existing ``out`` is replaced only if it is empty or holds ``marker`` (a former build).
    """
    out = out.absolute()
    if out.exists() and not (out.is_dir() and (not any(out.iterdir()) or (out / marker).is_file())):
        raise NotABuildFolder(f"{out} exists and is not a build folder (no {marker}); not replacing it")
    out.parent.mkdir(parents=True, exist_ok=True)
    from filelock import FileLock

    with FileLock(str(out.parent / f".{out.name}.lock")):
        _clean_stale(out)
        tmp = out.parent / f".{out.name}.new-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            for rel in sorted(files):
                dest = tmp / check_relative_path(rel)
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(files[rel])
            if out.is_dir() and _exchange(tmp, out):
                shutil.rmtree(tmp)
                return
            if out.exists():
                old = out.parent / f".{out.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
                os.replace(out, old)
                os.replace(tmp, out)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(tmp, out)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
