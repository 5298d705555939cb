"""Where a build keeps its cache: stdlib only, so the no-op check can ask before heavy imports."""

from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "OCCA_BUILD_CACHE"
JOBS_ENV = "OCCA_BUILD_JOBS"
MAX_DEFAULT_JOBS = 8


def cache_dir(project: Path, flag: str | os.PathLike[str] | None) -> Path:
    """``--cache`` beats ``$OCCA_BUILD_CACHE`` beats ``.occa-cache/`` beside the project file."""
    if flag:
        return Path(flag)
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return project.parent / ".occa-cache"


def default_jobs() -> int:
    """``$OCCA_BUILD_JOBS``, else the CPUs this process may use (at most MAX_DEFAULT_JOBS)."""
    value = os.environ.get(JOBS_ENV, "").strip()
    if value:
        try:
            jobs = int(value)
        except ValueError:
            jobs = 0
        if jobs < 1:
            from occa_build.errors import UserError

            raise UserError(f"${JOBS_ENV}: expected a positive number, got {value!r}")
        return jobs
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(MAX_DEFAULT_JOBS, cpus))
