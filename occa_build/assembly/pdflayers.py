"""The painter's polygons of the guide's diagrams drawn straight into WeasyPrint's PDF.

WeasyPrint parses an SVG path point by point in Python, which made drawing the diagrams' 216,000
polygon corners over a third of the guide's rendering time. Before rendering, ``lift`` takes the
leading plain polygon paths out of each diagram (what ``projection.polygons_svg`` and
``outline_svg`` write), leaving the rest (dots, labels, marks) in the image, and names the image;
WeasyPrint lays the page out as before, and ``drawer`` then writes the lifted paths as PDF
operators under the page's own content, at the image's place, scaled and clipped as the SVG would
be. In the SVG the lifted paths came first, over nothing; in the PDF they come first too, under
the rest of the page (the guide gives its diagrams no background), so what was drawn over them
still is.
"""

from __future__ import annotations

import base64
import re
from dataclasses import dataclass
from typing import Any, Callable

ID_PREFIX = "occa-layer-"
PX_PER_MM = 96.0 / 25.4
PT_PER_PX = 0.75

_IMG = re.compile(rb'<img class="diagram" ([^>]*?)src="data:image/svg\+xml;base64,([A-Za-z0-9+/=]+)"')
_SVG = re.compile(r'<svg xmlns="http://www.w3.org/2000/svg" width="([0-9.]+)mm" height="([0-9.]+)mm" '
                  r'viewBox="0 0 ([0-9.]+) ([0-9.]+)">')
_PATH = re.compile(r'<path fill="(none|#[0-9a-f]{6})" stroke="(none|#[0-9a-f]{6})"'
                   r'(?: stroke-width="([0-9.]+)" stroke-linejoin="round")?(?: stroke-dasharray="([0-9. ]+)")?'
                   r' d="([MLZ0-9 -]*)"/>')
_MOVE = re.compile(r"M(-?\d+ -?\d+)")
_LINE = re.compile(r"L(-?\d+ -?\d+)")


@dataclass(frozen=True)
class Layer:
    """Lifted paths of one diagram: its size on paper (mm), its viewBox size, its paths as PDF operators."""

    width_mm: float
    height_mm: float
    view_w: float
    view_h: float
    ops: bytes


def _rgb(colour: str, op: str) -> str:
    r, g, b = (int(colour[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
    return f"{r:.4g} {g:.4g} {b:.4g} {op}"


def path_ops(fill: str, stroke: str, width: str | None, dash: str | None, d: str) -> str:
    """One SVG path of ``M x y L x y ... Z`` subpaths (integers) as PDF operators, its own graphics state."""
    filled, stroked = fill != "none", stroke != "none"
    head = ["q"]
    if filled:
        head.append(_rgb(fill, "rg"))
    if stroked:
        head += [_rgb(stroke, "RG"), f"{width or '1'} w"] + ["1 j"] * (width is not None)
        if dash:
            head.append(f"[{dash}] 0 d")
    paint = {(True, True): "B", (True, False): "f", (False, True): "S", (False, False): "n"}[filled, stroked]
    body = _LINE.sub(r"\1 l ", _MOVE.sub(r"\1 m ", d)).replace("Z", "h ")
    return " ".join(head) + "\n" + body + paint + " Q\n"


def split_svg(svg: str) -> tuple[str, Layer] | None:
    """The SVG without its leading plain polygon paths, and those paths as a layer; None if it has none."""
    head = _SVG.match(svg)
    if head is None:
        return None
    at, ops = head.end(), []
    while (m := _PATH.match(svg, at)) is not None:
        ops.append(path_ops(*m.groups()))
        at = m.end()
    if not ops:
        return None
    w_mm, h_mm, vw, vh = (float(v) for v in head.groups())
    return svg[:head.end()] + svg[at:], Layer(w_mm, h_mm, vw, vh, "".join(ops).encode("ascii"))


def lift(html: bytes) -> tuple[bytes, dict[str, Layer]]:
    """The HTML with each diagram's leading polygon paths taken out of its image, and the image named
    for them; the lifted layers by name."""
    layers: dict[str, Layer] = {}

    def one(m: re.Match[bytes]) -> bytes:
        split = split_svg(base64.b64decode(m.group(2)).decode("utf-8"))
        if split is None:
            return m.group(0)
        svg, layer = split
        name = f"{ID_PREFIX}{len(layers)}"
        layers[name] = layer
        uri = base64.b64encode(svg.encode("utf-8"))
        return (b'<img class="diagram" id="' + name.encode() + b'" ' + m.group(1)
                + b'src="data:image/svg+xml;base64,' + uri + b'"')

    return _IMG.sub(one, html), layers


def layer_stream(layer: Layer, left_px: float, top_px: float, page_height_px: float) -> bytes:
    """PDF operators drawing ``layer`` in its image's box, whose top left corner is at (``left_px``,
    ``top_px``) CSS pixels from the page's top left: the viewBox fitted into the box, centred (SVG's
    default ``xMidYMid meet``), clipped to the viewBox."""
    bw, bh = layer.width_mm * PX_PER_MM, layer.height_mm * PX_PER_MM
    s = min(bw / layer.view_w, bh / layer.view_h)
    tx = left_px + 0.5 * (bw - layer.view_w * s)
    ty = top_px + 0.5 * (bh - layer.view_h * s)
    k = PT_PER_PX
    cm = f"{k * s:.9g} 0 0 {-k * s:.9g} {k * tx:.9g} {k * (page_height_px - ty):.9g} cm"
    clip = f"0 0 {layer.view_w:g} {layer.view_h:g} re W n"
    return f"q {cm} {clip}\n".encode("ascii") + layer.ops + b"Q\n"


def drawer(layers: dict[str, Layer]) -> Callable[[Any, Any], None]:
    """A WeasyPrint ``finisher`` that puts each layer under its page's content, at its image's anchor.
    Every layer must be drawn exactly once."""

    def finish(document: Any, pdf: Any) -> None:
        import pydyf

        drawn: set[str] = set()
        kids = pdf.pages["Kids"][::3]
        for page, number in zip(document.pages, kids):
            parts = []
            for name, where in page.anchors.items():
                if name in layers and name not in drawn:
                    left, top = float(where[0]), float(where[1])
                    parts.append(layer_stream(layers[name], left, top, float(page.height)))
                    drawn.add(name)
            if not parts:
                continue
            stream = pydyf.Stream([b"".join(parts)], compress=True)
            pdf.add_object(stream)
            pdf_page = pdf.objects[number]
            pdf_page["Contents"] = pydyf.Array([stream.reference, pdf_page["Contents"]])
        missing = sorted(set(layers) - drawn)
        if missing:
            raise RuntimeError(f"guide PDF: {len(missing)} diagram layers found no image to draw in "
                               f"({missing[0]}, ...)")

    return finish

