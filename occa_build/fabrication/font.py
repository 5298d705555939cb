"""A tiny single-stroke vector font (digits, capitals, a few marks) for engraving tags.

Glyphs live on a 4 x 6 grid (cap height 6); every stroke is an open or closed polyline, so a
knife, router or laser draws each one in a single pass. Lower-case letters are drawn as
small capitals. ``>`` and ``<`` are arrows. No TEXT entities are ever needed.
"""

from __future__ import annotations

import numpy as np

CAP = 6.0
WIDTH = 4.0
ADVANCE = 5.5

_GLYPHS: dict[str, str] = {
    "0": "1,0 0,1 0,5 1,6 3,6 4,5 4,1 3,0 1,0|0.8,1.2 3.2,4.8",
    "1": "1,5 2,6 2,0|1,0 3,0",
    "2": "0,5 1,6 3,6 4,5 4,4 0,0 4,0",
    "3": "0,5 1,6 3,6 4,5 4,4 3,3 1,3|3,3 4,2 4,1 3,0 1,0 0,1",
    "4": "3,0 3,6 0,2 4,2",
    "5": "4,6 0,6 0,3 3,3 4,2 4,1 3,0 0,0",
    "6": "4,5 3,6 1,6 0,5 0,1 1,0 3,0 4,1 4,2 3,3 0,3",
    "7": "0,6 4,6 1,0",
    "8": "1,3 0,4 0,5 1,6 3,6 4,5 4,4 3,3 1,3 0,2 0,1 1,0 3,0 4,1 4,2 3,3",
    "9": "0,1 1,0 3,0 4,1 4,5 3,6 1,6 0,5 0,4 1,3 4,3",
    "A": "0,0 0,4 2,6 4,4 4,0|0,3 4,3",
    "B": "0,0 0,6 3,6 4,5 4,4 3,3 0,3|3,3 4,2 4,1 3,0 0,0",
    "C": "4,5 3,6 1,6 0,5 0,1 1,0 3,0 4,1",
    "D": "0,0 0,6 2,6 4,4 4,2 2,0 0,0",
    "E": "4,6 0,6 0,0 4,0|0,3 3,3",
    "F": "4,6 0,6 0,0|0,3 3,3",
    "G": "4,5 3,6 1,6 0,5 0,1 1,0 3,0 4,1 4,3 2,3",
    "H": "0,0 0,6|4,0 4,6|0,3 4,3",
    "I": "1,6 3,6|2,6 2,0|1,0 3,0",
    "J": "1,6 4,6|3,6 3,1 2,0 1,0 0,1",
    "K": "0,0 0,6|4,6 0,2|1,3 4,0",
    "L": "0,6 0,0 4,0",
    "M": "0,0 0,6 2,3 4,6 4,0",
    "N": "0,0 0,6 4,0 4,6",
    "O": "1,0 0,1 0,5 1,6 3,6 4,5 4,1 3,0 1,0",
    "P": "0,0 0,6 3,6 4,5 4,4 3,3 0,3",
    "Q": "1,0 0,1 0,5 1,6 3,6 4,5 4,1 3,0 1,0|2,2 4,0",
    "R": "0,0 0,6 3,6 4,5 4,4 3,3 0,3|2,3 4,0",
    "S": "4,5 3,6 1,6 0,5 0,4 1,3 3,3 4,2 4,1 3,0 1,0 0,1",
    "T": "0,6 4,6|2,6 2,0",
    "U": "0,6 0,1 1,0 3,0 4,1 4,6",
    "V": "0,6 2,0 4,6",
    "W": "0,6 1,0 2,4 3,0 4,6",
    "X": "0,0 4,6|0,6 4,0",
    "Y": "0,6 2,3 4,6|2,3 2,0",
    "Z": "0,6 4,6 0,0 4,0",
    "-": "1,3 3,3",
    "+": "0,3 4,3|2,1 2,5",
    ".": "1.6,0 2.4,0 2.4,0.8 1.6,0.8 1.6,0",
    ":": "1.6,0 2.4,0 2.4,0.8 1.6,0.8 1.6,0|1.6,3 2.4,3 2.4,3.8 1.6,3.8 1.6,3",
    "/": "0,0 4,6",
    ">": "0,3 4,3|2.5,4.5 4,3 2.5,1.5",
    "<": "4,3 0,3|1.5,4.5 0,3 1.5,1.5",
    "#": "1,0 1,6|3,0 3,6|0,2 4,2|0,4 4,4",
    " ": "",
}

SMALL = 0.7


def _parse(spec: str) -> tuple[np.ndarray, ...]:
    """Glyph strokes from ``"x,y x,y|x,y ..."``."""
    return tuple(
        np.array([[float(c) for c in p.split(",")] for p in stroke.split()])
        for stroke in spec.split("|")
        if stroke.strip()
    )


GLYPHS: dict[str, tuple[np.ndarray, ...]] = {k: _parse(v) for k, v in _GLYPHS.items()}


def supported(text: str) -> bool:
    """True if every character of ``text`` has a glyph (lower case maps to small capitals)."""
    return all(c.upper() in GLYPHS for c in text)


def text_width(text: str, height: float) -> float:
    """Length of ``text`` at cap ``height`` from the first glyph's left to the last's right."""
    if not text:
        return 0.0
    s = height / CAP
    adv = [ADVANCE * (SMALL if c.islower() else 1.0) for c in text]
    last = WIDTH * (SMALL if text[-1].islower() else 1.0)
    return float(s * (sum(adv[:-1]) + last))


def text_polylines(
    text: str, height: float, origin: tuple[float, float] = (0.0, 0.0), direction: tuple[float, float] = (1.0, 0.0)
) -> list[np.ndarray]:
    """Strokes of ``text`` at cap ``height``, baseline starting at ``origin`` along ``direction``.

    Up is ``direction`` turned 90 degrees counter-clockwise, so text reads correctly when the
    frame is seen from +z. Raises ValueError on a character without a glyph.
    """
    bad = [c for c in text if c.upper() not in GLYPHS]
    if bad:
        raise ValueError(f"no engraving glyph for {bad[0]!r} in {text!r}")
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    rot = np.array([d, [-d[1], d[0]]])
    o = np.asarray(origin, np.float64)
    s = height / CAP
    out: list[np.ndarray] = []
    x = 0.0
    for c in text:
        k = SMALL if c.islower() else 1.0
        for stroke in GLYPHS[c.upper()]:
            local = stroke * (s * k) + np.array([x, 0.0])
            out.append(o + local @ rot)
        x += ADVANCE * s * k
    return out
