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
