"""Diagram polygons drawn straight into the PDF look as WeasyPrint draws the same SVG."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from assemblykit import tube_kit

from occa_build.assembly.groups import partition
from occa_build.assembly.guide import GuideInfo, guide_html, guide_pdf
from occa_build.assembly.pdflayers import ID_PREFIX, Layer, drawer, lift, path_ops, split_svg
from occa_build.assembly.sequence import plan
from occa_build.assembly.suspension import suspend

HEAD = '<svg xmlns="http://www.w3.org/2000/svg" width="40.0mm" height="20.1mm" viewBox="0 0 2000 1005">'


@pytest.fixture(scope="module")
def html() -> bytes:
    kit = tube_kit()
    grouping = partition(kit, 2, (2000.0, 2000.0, 2000.0))
    return guide_html(kit, grouping, plan(kit, grouping), suspend(kit, 3), GuideInfo(name="tube"))


def test_path_ops_are_the_svg_path_in_pdf_operators():
    ops = path_ops("#ff0000", "#000000", "2.2", "9 7", "M1 2L3 -4L5 6ZM7 8L9 10L11 12Z")
    assert ops.split("\n")[1] == "1 2 m 3 -4 l 5 6 l h 7 8 m 9 10 l 11 12 l h B Q"
    assert "1 0 0 rg" in ops and "0 0 0 RG" in ops and "2.2 w" in ops and "1 j" in ops and "[9 7] 0 d" in ops
    assert path_ops("#ffffff", "none", None, None, "M0 0L1 0L1 1Z").split("\n")[1].endswith("h f Q")
    assert path_ops("none", "#123456", "3", None, "M0 0L1 0L1 1Z").split("\n")[1].endswith("h S Q")


def test_only_the_leading_polygon_paths_are_lifted():
    """Dots (arcs), marks without a fill and labels stay in the SVG, in their order, over the lifted paths."""
    lead = ['<path fill="#8f8f8f" stroke="#a8a8a8" stroke-width="1" stroke-linejoin="round" d="M0 0L10 0L10 10Z"/>',
            '<path fill="none" stroke="#b3261e" stroke-width="2.2" stroke-linejoin="round" stroke-dasharray="9 7" '
            'd="M0 0L5 5L0 5Z"/>']
    rest = ['<path d="M1 1L2 2" stroke="#000" stroke-width="5"/>', '<text x="1" y="2">A</text>',
            '<path fill="#e3e3e3" stroke="none" d="M0 0L1 0L1 1Z"/>']
    svg, layer = split_svg(HEAD + "".join(lead + rest) + "</svg>")
    assert svg == HEAD + "".join(rest) + "</svg>"
    assert (layer.width_mm, layer.height_mm, layer.view_w, layer.view_h) == (40.0, 20.1, 2000.0, 1005.0)
    assert layer.ops.decode().count(" Q\n") == 2 and "[9 7] 0 d" in layer.ops.decode()
    assert split_svg(HEAD + "".join(rest) + "</svg>") is None


def test_every_diagram_is_lifted(html):
    lifted, layers = lift(html)
    assert len(layers) == html.count(b'<img class="diagram"') > 5
    assert lifted.count(b'id="' + ID_PREFIX.encode()) == len(layers)
    for uri in re.findall(rb'src="data:image/svg\+xml;base64,([^"]+)"', lifted):
        svg = base64.b64decode(uri).decode()
        first = svg[svg.index(">") + 1:].split(">", 1)[0]
        assert not first.startswith("<path fill=") or re.search(r' d="[^"]*a', first), first[:80]


def _pages(pdf: bytes, tmp_path: Path, name: str, dpi: int = 40) -> list[np.ndarray]:
    from PIL import Image

    src = tmp_path / f"{name}.pdf"
    src.write_bytes(pdf)
    subprocess.run(["pdftoppm", "-r", str(dpi), "-gray", str(src), str(tmp_path / name)], check=True)
    return [np.asarray(Image.open(p), np.float64) for p in sorted(tmp_path.glob(f"{name}-*.pgm"))]


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="needs poppler-utils (pdftoppm)")
def test_the_guide_looks_as_weasyprint_draws_its_svg(html, tmp_path):
    """Every page rasterised: ours against WeasyPrint drawing the whole SVG, and against the same
    pages with the lifted paths left out (so the comparison sees the diagrams)."""
    import weasyprint

    plain = weasyprint.HTML(string=html.decode("utf-8")).write_pdf()
    ours = guide_pdf(html)[0]
    bare = weasyprint.HTML(string=lift(html)[0].decode("utf-8")).write_pdf()
    a, b, c = (_pages(pdf, tmp_path, n) for pdf, n in ((plain, "plain"), (ours, "ours"), (bare, "bare")))
    assert len(a) == len(b) == len(c) > 5
    drawn = 0
    for k, (x, y, z) in enumerate(zip(a, b, c)):
        assert x.shape == y.shape
        assert np.abs(x - y).mean() < 0.3 and (np.abs(x - y) > 64).mean() < 5e-4, k
        drawn += (np.abs(x - z) > 64).mean() > 0.02
    assert drawn >= 5


def test_a_layer_without_its_image_stops_the_render(html):
    import weasyprint

    lifted, layers = lift(html)
    layers[ID_PREFIX + "lost"] = Layer(10.0, 10.0, 100.0, 100.0, b"")
    doc = weasyprint.HTML(string=lifted.decode("utf-8")).render()
    with pytest.raises(RuntimeError, match="found no image"):
        doc.write_pdf(finisher=drawer(layers))
