"""Canonical JSON and content digests: the only way bytes become keys."""

from __future__ import annotations

import hashlib
import json
from typing import Any

ALGORITHM = "b2"


def canonical_json(obj: Any) -> bytes:
    """Sorted keys, no whitespace, UTF-8, NaN/Infinity rejected: equal data, equal bytes."""
    return json.dumps(
        obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    ).encode("utf-8")


def pretty_json(obj: Any) -> bytes:
    """Deterministic, human-readable JSON for files a user opens (sorted keys, 2-space indent)."""
    return (json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode()


def digest(data: bytes) -> str:
    """BLAKE2b-256 of ``data``, tagged with the algorithm so it can change later."""
    return f"{ALGORITHM}:{hashlib.blake2b(data, digest_size=32).hexdigest()}"


def digest_json(obj: Any) -> str:
    return digest(canonical_json(obj))
