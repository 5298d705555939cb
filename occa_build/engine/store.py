"""Content-addressed cache: blobs by digest, action entries by key, written atomically.

Layout under the cache root::

    cas/ab/<hex>          artifact bytes, named by their BLAKE2b digest (read-only)
    ac/ab/<hex>.json      action key -> {"output": digest, "size", "manifest", "seconds"}
    nodes/<scope>/<task>.json   last manifest built for a task of one project (for explain)
    locks/<hex>.lock      per-key advisory locks (avoid duplicate work, not for correctness)
    tmp/                  staging on the same filesystem, then os.replace
    quarantine/           entries that failed verification, kept for inspection

A crash at any point leaves either no entry or a complete one. Every blob read is re-hashed;
a mismatch quarantines the entry and the task is rebuilt.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occa_build.engine.canonical import canonical_json, digest

Warn = Callable[[str], None]


class CorruptEntry(Exception):
    """A cache entry whose bytes do not match its name."""


def _hex(tagged: str) -> str:
    algo, _, hexpart = tagged.partition(":")
    if not hexpart or not all(c in "0123456789abcdef" for c in hexpart):
        raise ValueError(f"malformed digest {tagged!r}")
    return hexpart


@dataclass(frozen=True)
class ActionEntry:
    key: str
    output: str
    size: int
    manifest: dict[str, Any]
    seconds: float


class Store:
    """A cache directory shared by builds, processes and (with a shared path) machines."""

    def __init__(self, root: str | os.PathLike[str], warn: Warn | None = None):
        self.root = Path(root)
        self.warn: Warn = warn or (lambda msg: None)

    # -- paths ------------------------------------------------------------------------------
    def _blob_path(self, d: str) -> Path:
        h = _hex(d)
        return self.root / "cas" / h[:2] / h

    def _action_path(self, key: str) -> Path:
        h = _hex(key)
        return self.root / "ac" / h[:2] / f"{h}.json"

    def entry_files(self, key: str, output: str) -> tuple[Path, Path]:
        """The action entry of ``key`` and the blob of its ``output`` digest, as files."""
        return self._action_path(key), self._blob_path(output)

    def _node_path(self, scope: str, task: str) -> Path:
        return self.root / "nodes" / scope / f"{task}.json"

    # -- atomic writes ----------------------------------------------------------------------
    def _write_atomic(self, dest: Path, payload: bytes, mode: int = 0o644) -> None:
        tmpdir = self.root / "tmp"
        tmpdir.mkdir(parents=True, exist_ok=True)
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = tmpdir / f"{os.getpid()}-{uuid.uuid4().hex}"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(payload)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, dest)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            raise
        with contextlib.suppress(OSError):
            dfd = os.open(dest.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)

    # -- blobs ------------------------------------------------------------------------------
    def put_blob(self, payload: bytes) -> str:
        d = digest(payload)
        path = self._blob_path(d)
        if not (path.exists() and path.stat().st_size == len(payload)):
            self._write_atomic(path, payload, 0o444)
        return d

    def get_blob(self, d: str) -> bytes:
        """The blob's bytes, re-hashed; raises CorruptEntry (after quarantining) on mismatch."""
        path = self._blob_path(d)
        try:
            payload = path.read_bytes()
        except FileNotFoundError:
            raise CorruptEntry(f"blob {d} is missing") from None
        if digest(payload) != d:
            self.quarantine(path, f"blob {d} does not match its digest")
            raise CorruptEntry(f"blob {d} does not match its digest")
        return payload

    # -- action entries ---------------------------------------------------------------------
    def get_action(self, key: str) -> ActionEntry | None:
        """The entry for ``key`` if present and sound; a damaged one is quarantined (a miss)."""
        path = self._action_path(key)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            return None
        try:
            obj = json.loads(raw)
            entry = ActionEntry(key, obj["output"], int(obj["size"]), obj["manifest"], float(obj["seconds"]))
            if obj.get("key") != key:
                raise ValueError("entry names another key")
            blob = self._blob_path(entry.output)
            if not blob.exists():
                raise ValueError(f"its blob {entry.output} is missing")
            if blob.stat().st_size != entry.size:
                self.quarantine(blob, f"blob {entry.output} has the wrong size")
                raise ValueError(f"its blob {entry.output} has the wrong size")
        except (ValueError, KeyError, TypeError) as exc:
            self.quarantine(path, f"action entry {key}: {exc}")
            return None
        return entry

    def put_action(self, key: str, output: str, size: int, manifest: dict[str, Any], seconds: float) -> None:
        obj = {"key": key, "output": output, "size": size, "manifest": manifest, "seconds": round(seconds, 6)}
        self._write_atomic(self._action_path(key), canonical_json(obj))

    def touch(self, key: str) -> None:
        """Mark an entry as used now (gc keeps recently used entries)."""
        with contextlib.suppress(OSError):
            os.utime(self._action_path(key))

    # -- node records (explain) -------------------------------------------------------------
    def get_node(self, scope: str, task: str) -> dict[str, Any] | None:
        try:
            return json.loads(self._node_path(scope, task).read_bytes())
        except (FileNotFoundError, ValueError):
            return None

    def put_node(self, scope: str, task: str, record: dict[str, Any]) -> None:
        path = self._node_path(scope, task)
        payload = canonical_json(record)
        with contextlib.suppress(FileNotFoundError):
            if path.read_bytes() == payload:
                return
        self._write_atomic(path, payload)

    # -- locks ------------------------------------------------------------------------------
    @contextlib.contextmanager
    def lock(self, key: str) -> Iterator[None]:
        """Per-key advisory lock so two processes never compute the same key at once."""
        from filelock import FileLock

        locks = self.root / "locks"
        locks.mkdir(parents=True, exist_ok=True)
        with FileLock(str(locks / f"{_hex(key)}.lock")):
            yield

    @contextlib.contextmanager
    def shared(self, exclusive: bool = False) -> Iterator[None]:
        """Builds hold this shared, gc exclusive, so gc never deletes under a running build."""
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root / "gc.lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            yield
        finally:
            os.close(fd)

    # -- maintenance ------------------------------------------------------------------------
    def quarantine(self, path: Path, why: str) -> None:
        qdir = self.root / "quarantine"
        qdir.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileNotFoundError):
            os.replace(path, qdir / f"{path.name}.{uuid.uuid4().hex[:8]}")
            self.warn(f"cache: {why}; moved to {qdir} and rebuilding")

    def actions(self) -> Iterator[Path]:
        yield from sorted((self.root / "ac").glob("*/*.json"))

    def blobs(self) -> Iterator[Path]:
        yield from sorted((self.root / "cas").glob("*/*"))

    def verify(self, repair: bool = False) -> list[str]:
        """Re-hash every blob and check every entry; with ``repair`` quarantine the bad ones."""
        problems: list[str] = []
        for blob in self.blobs():
            d = f"b2:{blob.name}"
            if digest(blob.read_bytes()) != d:
                problems.append(f"blob {d}: content does not match its digest")
                if repair:
                    self.quarantine(blob, f"blob {d} does not match its digest")
        for path in self.actions():
            key = f"b2:{path.stem}"
            try:
                obj = json.loads(path.read_bytes())
                blob = self._blob_path(obj["output"])
                if obj["key"] != key:
                    raise ValueError("entry names another key")
                if not blob.exists():
                    raise ValueError(f"blob {obj['output']} missing")
                if blob.stat().st_size != int(obj["size"]):
                    raise ValueError(f"blob {obj['output']} has the wrong size")
            except (ValueError, KeyError, TypeError) as exc:
                problems.append(f"entry {key}: {exc}")
                if repair:
                    self.quarantine(path, f"entry {key}: {exc}")
        return problems

    def gc(self, max_age_days: float = 30.0) -> dict[str, int]:
        """Drop entries unused for ``max_age_days`` (unless a project's last build used them),
        then blobs no entry references, stale temp files, locks and the quarantine."""
        with self.shared(exclusive=True):
            now = time.time()
            live = {rec.get("key") for rec in self._node_records()}
            removed = {"entries": 0, "blobs": 0, "temp": 0, "quarantine": 0}
            referenced: set[str] = set()
            for path in self.actions():
                key = f"b2:{path.stem}"
                try:
                    obj = json.loads(path.read_bytes())
                    out = obj["output"]
                except (ValueError, KeyError):
                    obj, out = None, None
                old = now - path.stat().st_mtime > max_age_days * 86400
                if obj is None or (old and key not in live):
                    path.unlink()
                    removed["entries"] += 1
                else:
                    referenced.add(out)
            for blob in self.blobs():
                if f"b2:{blob.name}" not in referenced:
                    blob.unlink()
                    removed["blobs"] += 1
            for sub, name in (("tmp", "temp"), ("locks", "temp"), ("quarantine", "quarantine")):
                for p in sorted((self.root / sub).glob("*")):
                    with contextlib.suppress(OSError):
                        p.unlink()
                        removed[name] += 1
            return removed

    def _node_records(self) -> Iterator[dict[str, Any]]:
        for path in sorted((self.root / "nodes").glob("*/*.json")):
            with contextlib.suppress(ValueError, OSError):
                yield json.loads(path.read_bytes())
