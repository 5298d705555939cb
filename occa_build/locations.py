"""Where a build keeps its cache: stdlib only, so the no-op check can ask before heavy imports."""

from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "OCCA_BUILD_CACHE"


def cache_dir(project: Path, flag: str | os.PathLike[str] | None) -> Path:
    """``--cache`` beats ``$OCCA_BUILD_CACHE`` beats ``.occa-cache/`` beside the project file."""
    if flag:
        return Path(flag)
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return project.parent / ".occa-cache"
