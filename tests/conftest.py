from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import occa_build  # noqa: F401  (first: pins the arithmetic before numpy loads, as the command line does)

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def project_file(tmp_path: Path):
    """Write a project file into a fresh folder; returns a function text -> path."""

    def make(text: str, name: str = "occa.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return make


def run_cli(*args: str, cwd: Path, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    full_env = {**os.environ, **(env or {})}
    full_env.pop("OCCA_BUILD_CACHE", None) if env is None or "OCCA_BUILD_CACHE" not in env else None
    return subprocess.run([sys.executable, "-m", "occa_build", *args], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=timeout)


def tree_bytes(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by relative path; report.json without its per-run fields."""
    import json

    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            rel = p.relative_to(folder).as_posix()
            data = p.read_bytes()
            if p.name == "report.json":
                rep = json.loads(data)
                for t in rep.get("tasks", {}).values():
                    for k in ("status", "seconds", "compute_seconds"):
                        t.pop(k, None)
                data = json.dumps(rep, sort_keys=True).encode()
            out[rel] = data
    return out
