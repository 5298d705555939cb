"""The assembly guide: planned pages, counts equal the data, real diagrams, escaping, determinism."""

from __future__ import annotations

import dataclasses
import io
import math
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pypdf
import pytest
from assemblykit import occa_assembly, tube_kit

from occa_build.assembly.groups import partition
from occa_build.assembly.guide import GuideInfo, guide_html, guide_pdf, render_guide
from occa_build.assembly.sequence import plan
from occa_build.assembly.suspension import suspend

NASTY = "<script>alert(1)</script> & <b>bold</b>"
HERE = Path(__file__).resolve().parent


def small_inputs():
    kit = tube_kit()
    grouping = partition(kit, 2, (2000.0, 2000.0, 2000.0))
    return kit, grouping, plan(kit, grouping), suspend(kit, 3)


@pytest.fixture(scope="module")
def small():
    kit, grouping, p, sus = small_inputs()
    info = GuideInfo(name="tube", title=NASTY, author="Lab & <Co>", spares=0.1)
    guide = render_guide(kit, grouping, p, sus, info)
    reader = pypdf.PdfReader(io.BytesIO(guide.pdf))
    return kit, grouping, p, sus, guide, reader, [pg.extract_text() for pg in reader.pages]


def test_pages_follow_the_plan(small):
    kit, grouping, p, _, guide, reader, text = small
    assert len(reader.pages) == len(guide.pages)
    step_pages = [i for i, s in enumerate(guide.pages) if s.startswith("step-")]
    assert [guide.pages[i] for i in step_pages] == [f"step-{s.group + 1}-{s.number}" for s in p.steps]
    for i, st in zip(step_pages, p.steps):
        of = len(p.group_steps(st.group))
        assert f"Group {st.group + 1} · Step {st.number} of {of}" in text[i]
        assert f"Rivets this step: {len(st.rivets)}" in text[i]
    assert len(reader.outline) >= 5


def test_main_part_then_appendices_each_numbered_on_its_own(small):
    """Cover to suspension are pages 1..n; the bill of materials A-1.., the sheets B-1.., in the
    footers and as the PDF's page labels."""
    _, _, _, _, guide, reader, text = small
    parts = {"": [i for i, s in enumerate(guide.pages) if s not in ("bom", "sheets")],
             "A-": [i for i, s in enumerate(guide.pages) if s == "bom"],
             "B-": [i for i, s in enumerate(guide.pages) if s == "sheets"]}
    assert parts[""] + parts["A-"] + parts["B-"] == list(range(len(reader.pages)))
    for prefix, pages in parts.items():
        assert pages, prefix
        for k, i in enumerate(pages, start=1):
            assert f"Page {prefix}{k} of {prefix}{len(pages)}" in text[i]
            assert reader.page_labels[i] == f"{prefix}{k}"
    assert NASTY in " ".join(text[parts["A-"][0]].split())  # the running title, as a CSS string, as text


def test_totals_equal_the_data(small):
    kit, grouping, p, sus, guide, _, text = small
    tools = text[guide.pages.index("tools")]
    spares = math.ceil(0.1 * kit.n_rivets)
    assert f"Rivets in total {kit.n_rivets}" in tools
    assert f"Spares (10 %) {spares}" in tools
    assert f"Rivets to order {kit.n_rivets + spares}" in tools
    assert f"Parts: {kit.n_strips} strips" in tools
    assert sum(len(s.rivets) for s in p.steps) + len(grouping.cut_rivets) == kit.n_rivets
    bom = "\n".join(t for t, s in zip(text, guide.pages) if s == "bom")
    assert all(tag in bom for tag in kit.tags)
    assert f"{kit.n_strips} parts" in bom


def test_contents_give_the_right_page_numbers(small):
    _, _, _, _, guide, _, text = small
    reader = small[5]
    toc = text[guide.pages.index("contents")]
    for label, anchor in (("Suspension", "suspension"), ("Group 2", "group-2"), ("Appendix A · Bill of materials", "bom"),
                          ("Appendix B · Cut sheets", "sheets")):
        line = next(ln for ln in toc.splitlines() if ln.startswith(label))
        assert re.findall(r"([AB]-\d+|\d+)\s*$", line)[0] == reader.page_labels[guide.pages.index(anchor)]
    assert reader.page_labels[guide.pages.index("suspension")] == str(guide.pages.index("suspension") + 1)


def test_markup_is_text_not_markup(small):
    kit, grouping, p, sus, guide, _, text = small
    html = guide.html.decode()
    assert "<script>" not in html and "<b>bold" not in html and "<Co>" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;bold&lt;/b&gt;" in html
    assert NASTY in " ".join(text[0].split())
    odd = dataclasses.replace(kit, tags=tuple(f"<u>{t}</u>&" for t in kit.tags))
    html2 = guide_html(odd, grouping, p, sus, GuideInfo()).decode()
    assert "<u>" not in html2 and "&lt;u&gt;B-01&lt;/u&gt;&amp;" in html2


def test_html_has_no_paths_or_clock(small):
    html = small[4].html.decode()
    for bad in ("/work", "/tmp", "/home", "/root", "file:", "site-packages"):
        assert bad not in html
    assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d", html)
    assert not re.search(r"\b\d\d:\d\d:\d\d\b", html)


def _raster(pdf: bytes, page: int, tmp_path: Path, dpi: int = 30) -> np.ndarray:
    from PIL import Image

    src = tmp_path / "g.pdf"
    src.write_bytes(pdf)
    subprocess.run(["pdftoppm", "-r", str(dpi), "-f", str(page), "-l", str(page), "-png", str(src),
                    str(tmp_path / "p")], check=True)
    out = sorted(tmp_path.glob("p-*.png"))[-1]
    img = np.asarray(Image.open(out).convert("RGB")).astype(np.int64)
    out.unlink()
    return img


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="needs poppler-utils (pdftoppm)")
def test_diagrams_are_drawn(small, tmp_path):
    _, _, p, _, guide, _, _ = small
    for anchor in ("cover", "groups", "suspension", "step-1-2", "join-1"):
        img = _raster(guide.pdf, guide.pages.index(anchor) + 1, tmp_path)
        ink = (img < 235).any(axis=2).mean()
        assert ink > 0.04, (anchor, ink)
    img = _raster(guide.pdf, guide.pages.index("step-1-2") + 1, tmp_path)
    new = [np.array([0xb3, 0x26, 0x1e]), np.array([0xf4, 0xa3, 0x00])]
    hl = sum((np.abs(img - c).sum(axis=2) < 60).mean() for c in new)
    assert hl > 0.003


def test_pdf_bytes_are_identical_across_runs(small):
    kit, grouping, p, sus, guide, _, _ = small
    info = GuideInfo(name="tube", title=NASTY, author="Lab & <Co>", spares=0.1)
    assert render_guide(kit, grouping, p, sus, info).pdf == guide.pdf
    script = ("import sys; sys.path.insert(0, %r)\n"
              "from test_guide import small_inputs, NASTY\n"
              "from occa_build.assembly.guide import GuideInfo, render_guide\n"
              "k, g, p, s = small_inputs()\n"
              "sys.stdout.buffer.write(render_guide(k, g, p, s, GuideInfo(name='tube', title=NASTY, "
              "author='Lab & <Co>', spares=0.1)).pdf)\n") % str(HERE)
    time.sleep(1.1)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, check=True, timeout=300).stdout
    assert out == guide.pdf


def test_paper_size_and_sheets(small, tmp_path):
    from PIL import Image

    kit, grouping, p, sus = small[:4]
    secret = tmp_path / "secret.png"
    Image.new("RGB", (8, 8), (255, 0, 0)).save(secret)
    sheet = (b'<svg xmlns="http://www.w3.org/2000/svg" width="100" height="160" viewBox="0 0 100 160">'
             b'<rect x="5" y="5" width="90" height="150" fill="none" stroke="#000"/>'
             b'<image href="' + secret.as_uri().encode() + b'" width="50" height="50"/></svg>')
    html = guide_html(kit, grouping, p, sus, GuideInfo(paper="A3"), sheets=[sheet, sheet])
    pdf, pages = guide_pdf(html)
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    box = reader.pages[0].mediabox
    assert (float(box.width), float(box.height)) == pytest.approx((841.89, 1190.55), abs=0.5)
    page = reader.pages[pages.index("sheets")]
    assert "Sheet 1" in page.extract_text() and "Sheet 2" in page.extract_text()
    assert len(page.images) == 0, "a sheet SVG pulled in a local file"
    a4 = small[5].pages[0].mediabox
    assert (float(a4.width), float(a4.height)) == pytest.approx((595.28, 841.89), abs=0.5)
    assert "No nested sheets" in small[6][small[4].pages.index("sheets")]


@pytest.mark.slow
def test_occa_guide_renders_in_time():
    kit, grouping, p, sus = occa_assembly()
    t = time.perf_counter()
    guide = render_guide(kit, grouping, p, sus, GuideInfo(name="occa", title="Occa"))
    seconds = time.perf_counter() - t
    reader = pypdf.PdfReader(io.BytesIO(guide.pdf))
    assert len(reader.pages) == len(guide.pages)
    assert sum(s.startswith("step-") for s in guide.pages) == len(p.steps)
    tools = reader.pages[guide.pages.index("tools")].extract_text()
    assert f"Rivets in total {kit.n_rivets}" in tools and f"Parts: {kit.n_strips} strips" in tools
    assert seconds < 120, seconds
