"""Per-part SVG previews, hand-written so the bytes depend only on the part (no TEXT elements).

The part is drawn seen from its visible face (y up, as in the part frame): outline and holes
in red (cut), engraving in blue (score), sheet colour as fill.
"""

from __future__ import annotations

from html import escape

import numpy as np

from occa_build.fabrication.parts import Part

FILL = {"inner": "#3a3a3a", "outer": "#f4f4f0"}
CUT = "#e00000"
ENGRAVE = "#0050ff"


def _num(x: float) -> str:
    s = f"{x:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _points(p: np.ndarray) -> str:
    return " ".join(f"{_num(a)},{_num(b)}" for a, b in p)


def part_svg(part: Part, pad: float = 5.0) -> bytes:
    """A standalone SVG (mm units) of one part."""
    lo = part.outline.min(axis=0) - pad
    hi = part.outline.max(axis=0) + pad
    w, h = hi - lo
    flip = f"matrix(1 0 0 -1 {_num(-lo[0])} {_num(hi[1])})"
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_num(w)}mm" height="{_num(h)}mm" '
        f'viewBox="0 0 {_num(w)} {_num(h)}">',
        f"<title>{part.id}</title>",
        f'<g transform="{flip}" fill="none" stroke-linejoin="round" stroke-linecap="round">',
        f'<polygon points="{_points(part.outline)}" fill="{FILL.get(part.colour, "#ccc")}" stroke="{CUT}" '
        'stroke-width="0.3"/>',
    ]
    for (x, y), d in zip(part.holes, part.hole_diameter):
        lines.append(f'<circle cx="{_num(x)}" cy="{_num(y)}" r="{_num(d / 2)}" fill="#ffffff" stroke="{CUT}" '
                     'stroke-width="0.3"/>')
    for pl in part.engraving:
        lines.append(f'<polyline points="{_points(pl)}" stroke="{ENGRAVE}" stroke-width="0.3"/>')
    lines += ["</g>", "</svg>", ""]
    return "\n".join(lines).encode()


def _path(rings: list[np.ndarray]) -> str:
    return "".join("M" + "L".join(f"{_num(a)} {_num(b)}" for a, b in r) + "Z" for r in rings)


def sheet_thumbnail_svg(width: float, height: float, colour: str, parts: list[Part], label_mm: float = 32.0) -> bytes:
    """A light SVG of one nested sheet for printed overviews: every outline in one path, each part
    labelled with its id along its long side. Holes and engraving are left to the cut files."""
    from shapely import Polygon

    from occa_build.fabrication.nest_geometry import long_axis_angle

    rings = [np.round(p.outline, 1) for p in parts]
    lines = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_num(width)}mm" height="{_num(height)}mm" '
        f'viewBox="0 0 {_num(width)} {_num(height)}">',
        f'<rect x="0" y="0" width="{_num(width)}" height="{_num(height)}" fill="#ffffff"/>',
        f'<g transform="matrix(1 0 0 -1 0 {_num(height)})">',
        f'<path fill="{FILL.get(colour, "#ccc")}" stroke="{CUT}" stroke-width="2" d="{_path(rings)}"/>',
        "</g>",
        f'<g font-family="DejaVu Sans, sans-serif" font-size="{_num(label_mm)}" text-anchor="middle" '
        f'fill="{"#ffffff" if colour == "inner" else "#000000"}">',
    ]
    for p in parts:
        x, y = Polygon(p.outline).representative_point().coords[0]
        a = (long_axis_angle(p.outline) + 90.0) % 180.0 - 90.0
        lines.append(f'<text transform="translate({_num(x)} {_num(height - y)}) rotate({_num(-a)})" '
                     f'y="{_num(0.35 * label_mm)}">{escape(p.id)}</text>')
    lines += ["</g>", "</svg>", ""]
    return "\n".join(lines).encode()
