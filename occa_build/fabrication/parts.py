"""Flat parts: the contract between unrolling (strips -> parts) and nesting/cut files.

Coordinates are millimetres in the part's own frame, seen from the visible face (the face that
shows when the part is installed), so a part is placed on a sheet by rotation and translation
only: never mirrored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Part:
    """One cut piece: outline, rivet holes and single-stroke engraving, in its own 2D frame."""

    id: str  # tag, e.g. "B-07", "W-112", "W-031a"
    colour: str  # "inner" | "outer"
    outline: np.ndarray  # (N, 2) float64, counter-clockwise, not repeating the first point
    holes: np.ndarray  # (H, 2) float64 hole centres
    hole_diameter: np.ndarray  # (H,) float64
    hole_rivets: np.ndarray  # (H,) int64 rivet index each hole belongs to (-1 for none)
    engraving: tuple[np.ndarray, ...] = field(default_factory=tuple)  # (M_i, 2) polylines
    strip: int = -1  # index of the strip this part comes from
    segment: int = 0  # 0 for a whole strip, 1.. for splice segments

    def area(self) -> float:
        x, y = self.outline[:, 0], self.outline[:, 1]
        return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _ragged(chunks: list[np.ndarray], width: int, dtype: type = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate arrays of rows; offsets (n + 1,) say where each chunk starts."""
    sizes = [len(c) for c in chunks]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    flat = np.concatenate([np.asarray(c, dtype).reshape(-1, width) for c in chunks]) if chunks else np.zeros((0, width))
    return (flat.reshape(-1) if width == 1 else flat).astype(dtype), offsets


def pack_parts(parts: list[Part] | tuple[Part, ...]) -> tuple[dict[str, np.ndarray], dict]:
    """Parts as flat arrays and JSON data (for a pickle-free cache); inverse of :func:`unpack_parts`."""
    lines = [line for p in parts for line in p.engraving]
    arrays = {}
    arrays["outline"], arrays["outline_offsets"] = _ragged([p.outline for p in parts], 2)
    arrays["holes"], arrays["hole_offsets"] = _ragged([p.holes for p in parts], 2)
    arrays["hole_diameter"], _ = _ragged([p.hole_diameter for p in parts], 1)
    arrays["hole_rivets"], _ = _ragged([p.hole_rivets for p in parts], 1, np.int64)
    arrays["engraving"], arrays["engraving_offsets"] = _ragged(lines, 2)
    arrays["engraving_per_part"] = np.concatenate([[0], np.cumsum([len(p.engraving) for p in parts])]).astype(np.int64)
    data = {"ids": [p.id for p in parts], "colours": [p.colour for p in parts],
            "strips": [p.strip for p in parts], "segments": [p.segment for p in parts]}
    return arrays, data


def unpack_parts(arrays: dict[str, np.ndarray], data: dict) -> list[Part]:
    o, h, e, ep = (arrays["outline_offsets"], arrays["hole_offsets"], arrays["engraving_offsets"],
                   arrays["engraving_per_part"])
    outline, holes, hd, hr, eng = (arrays["outline"], arrays["holes"], arrays["hole_diameter"],
                                   arrays["hole_rivets"], arrays["engraving"])
    lines = [eng[e[k]:e[k + 1]] for k in range(len(e) - 1)]
    return [
        Part(pid, colour, outline[o[i]:o[i + 1]], holes[h[i]:h[i + 1]], hd[h[i]:h[i + 1]], hr[h[i]:h[i + 1]],
             tuple(lines[ep[i]:ep[i + 1]]), strip, segment)
        for i, (pid, colour, strip, segment) in enumerate(
            zip(data["ids"], data["colours"], data["strips"], data["segments"]))
    ]
