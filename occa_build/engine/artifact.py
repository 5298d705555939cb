"""Task outputs as plain data, serialised to deterministic, pickle-free bytes.

An artifact is a stored zip (no compression, fixed timestamps, sorted members) holding
``data.json`` (JSON-able values), ``report.json`` (sections for the build report),
``arrays/<name>.npy`` (numpy arrays, no object dtype) and ``files/<path>`` (bytes to place in
the build output). Stored, not deflated, so the bytes do not depend on the zlib version.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from typing import Any

from occa_build.engine.canonical import canonical_json

_EPOCH = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class Artifact:
    """What a task returns: data, arrays, output files and report sections."""

    data: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, Any] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)


def _member(zf: zipfile.ZipFile, name: str, payload: bytes) -> None:
    info = zipfile.ZipInfo(name, date_time=_EPOCH)
    info.compress_type = zipfile.ZIP_STORED
    info.external_attr = 0o644 << 16
    info.create_system = 3
    zf.writestr(info, payload)


def _npy(array: Any) -> bytes:
    import numpy as np

    arr = np.ascontiguousarray(array)
    if arr.dtype.hasobject:
        raise TypeError("object arrays cannot be stored (they would need pickle)")
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, allow_pickle=False)
    return buf.getvalue()


def dumps(artifact: Artifact) -> bytes:
    """Serialise deterministically: the same artifact always gives the same bytes."""
    for path in artifact.files:
        check_relative_path(path)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        members = {"data.json": canonical_json(artifact.data), "report.json": canonical_json(artifact.report)}
        members.update({f"arrays/{k}.npy": _npy(v) for k, v in artifact.arrays.items()})
        members.update({f"files/{k}": bytes(v) for k, v in artifact.files.items()})
        for name in sorted(members):
            _member(zf, name, members[name])
    return buf.getvalue()


class LazyArrays(dict):
    """Arrays decoded from .npy bytes on first access (no numpy import until needed)."""

    def __init__(self, raw: dict[str, bytes]):
        super().__init__()
        self._raw = raw

    def __getitem__(self, key: str) -> Any:
        if not dict.__contains__(self, key):
            import numpy as np

            dict.__setitem__(self, key, np.lib.format.read_array(io.BytesIO(self._raw[key]), allow_pickle=False))
        return dict.__getitem__(self, key)

    def __contains__(self, key: object) -> bool:
        return key in self._raw

    def __iter__(self):
        return iter(sorted(self._raw))

    def __len__(self) -> int:
        return len(self._raw)

    def keys(self):  # type: ignore[override]
        return sorted(self._raw)

    def items(self):  # type: ignore[override]
        return [(k, self[k]) for k in self.keys()]


def loads(payload: bytes) -> Artifact:
    """Inverse of :func:`dumps`; never unpickles."""
    import json

    with zipfile.ZipFile(io.BytesIO(payload)) as zf:
        raw = {info.filename: zf.read(info) for info in zf.infolist()}
    arrays = {k[len("arrays/") : -len(".npy")]: v for k, v in raw.items() if k.startswith("arrays/")}
    files = {k[len("files/") :]: v for k, v in raw.items() if k.startswith("files/")}
    return Artifact(
        data=json.loads(raw["data.json"]),
        arrays=LazyArrays(arrays),
        files=files,
        report=json.loads(raw["report.json"]),
    )


def check_relative_path(path: str) -> str:
    """An output path must stay inside the build folder: relative, '/'-separated, no '..'."""
    parts = path.split("/")
    if not path or path.startswith("/") or "\\" in path or any(p in ("", ".", "..") for p in parts):
        raise ValueError(f"unsafe output path {path!r}")
    return path
