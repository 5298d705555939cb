"""Cut files read back independently with ezdxf: every part once, inside, spaced, holes kept, byte-stable."""

from __future__ import annotations

import re
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from shapely import Point, Polygon, STRtree

from occa_build.fabrication.cutfiles import write_cut_files
from occa_build.fabrication.machine import bom_csv, bom_rows, material_use, sheet_time
from occa_build.fabrication.materials import Cutter, find_material
from occa_build.fabrication.nesting import SheetSpec, nest
from synthparts import occa_like, small_set

SPEC = SheetSpec(spacing=5.0, kerf=0.2, margin=10.0, rotation="free", time_budget=0.5)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    parts = small_set(seed=11, n=10) + occa_like(seed=12, n_inner=8, n_outer=10)
    result = nest(parts, SPEC)
    cutter = Cutter("laser", kerf=0.2, fume_extraction_rated=True)
    out = tmp_path_factory.mktemp("cut")
    paths = write_cut_files(parts, result, cutter, out)
    return parts, result, cutter, out, paths


def read_sheet(path: Path):
    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    outers = [Polygon([tuple(v) for v in e.get_points("xy")]) for e in msp.query("LWPOLYLINE[layer=='CUT_OUTER']")]
    closed = all(e.closed for e in msp.query("LWPOLYLINE[layer=='CUT_OUTER']"))
    circles = [(Point(e.dxf.center.x, e.dxf.center.y), e.dxf.radius) for e in msp.query("CIRCLE")]
    points = [Point(e.dxf.location.x, e.dxf.location.y) for e in msp.query("POINT")]
    engr = [np.array(list(e.get_points("xy"))) for e in msp.query("LWPOLYLINE[layer=='ENGRAVE']")]
    return doc, outers, closed, circles, points, engr


def test_every_part_exactly_once_inside_spaced_with_its_holes(job):
    parts, result, cutter, out, paths = job
    dxfs = sorted(p for p in paths if p.suffix == ".dxf")
    assert len(dxfs) == len(result.sheets)
    unmatched = {p.id: p for p in parts}
    total_holes = 0
    for path in dxfs:
        doc, outers, closed, circles, points, engr = read_sheet(path)
        assert closed and not points
        colour = re.search(r"-(inner|outer)\.dxf$", path.name).group(1)
        for poly in outers:
            assert poly.is_valid
            x0, y0, x1, y1 = poly.bounds
            m = SPEC.margin
            assert x0 >= m - 1e-6 and y0 >= m - 1e-6 and x1 <= SPEC.width - m + 1e-6 and y1 <= SPEC.height - m + 1e-6
        tree = STRtree(outers)
        a, b = tree.query(outers, predicate="dwithin", distance=SPEC.gap - 1e-3)
        assert not [(i, j) for i, j in zip(a, b) if i < j]
        owner = [[k for k, poly in enumerate(outers) if poly.contains(c)] for c, _ in circles]
        assert all(len(o) == 1 for o in owner), "every hole lies inside exactly one part"
        assert all(len([k for k, poly in enumerate(outers) if poly.contains(Point(*s[0]))]) == 1 for s in engr)
        total_holes += len(circles)
        for k, poly in enumerate(outers):
            nholes = sum(o == [k] for o in owner)
            match = [pid for pid, p in unmatched.items() if p.colour == colour and len(p.holes) == nholes
                     and abs(Polygon(p.outline).area - poly.area) < 1e-3 * poly.area
                     and abs(Polygon(p.outline).length - poly.length) < 1e-3 * poly.length]
            assert match, f"{path.name}: contour {k} matches no input part"
            del unmatched[match[0]]
    assert not unmatched
    assert total_holes == sum(len(p.holes) for p in parts)


def test_dxf_conventions(job):
    _, _, _, _, paths = job
    for path in (p for p in paths if p.suffix == ".dxf"):
        doc = ezdxf.readfile(path)
        assert doc.dxfversion == "AC1024"
        assert doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
        auditor = doc.audit()
        assert not auditor.errors and not auditor.fixes
        types = {e.dxftype() for e in doc.modelspace()}
        assert types <= {"LWPOLYLINE", "CIRCLE", "POINT"}
        assert not types & {"SPLINE", "TEXT", "MTEXT"}
        for name, rgb in {"CUT_OUTER": (255, 0, 0), "CUT_INNER": (0, 255, 0), "ENGRAVE": (0, 0, 255)}.items():
            assert doc.layers.get(name).rgb == rgb
        keys = [(e.dxftype(), e.dxf.layer, tuple(np.round(np.ravel(list(e.get_points("xy"))), 4))
                 if e.dxftype() == "LWPOLYLINE" else (round(e.dxf.center.x, 4), round(e.dxf.center.y, 4), e.dxf.radius))
                for e in doc.modelspace() if e.dxftype() in ("LWPOLYLINE", "CIRCLE")]
        assert len(keys) == len(set(keys)), "duplicate entities"
        assert ezdxf.options.write_fixed_meta_data_for_testing is False


def test_inner_features_come_before_their_outer_contour(job):
    _, _, _, _, paths = job
    doc = ezdxf.readfile(next(p for p in paths if p.suffix == ".dxf"))
    outers = []
    for e in doc.modelspace():
        if e.dxf.layer == "CUT_OUTER":
            outers.append(Polygon([tuple(v) for v in e.get_points("xy")]))
        elif e.dxftype() == "CIRCLE":
            pt = Point(e.dxf.center.x, e.dxf.center.y)
            assert not any(o.contains(pt) for o in outers), "a hole was emitted after its part's outline"


def test_files_are_byte_identical_across_runs(job, tmp_path):
    parts, _, cutter, out, paths = job
    again = write_cut_files(parts, nest(parts, SPEC), cutter, tmp_path)
    assert [p.name for p in again] == [p.name for p in paths]
    for a, b in zip(paths, again):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_svg_and_png_previews(job):
    _, result, _, _, paths = job
    svgs = [p for p in paths if p.suffix == ".svg"]
    pngs = [p for p in paths if p.suffix == ".png"]
    assert len(svgs) == len(pngs) == len(result.sheets)
    import xml.etree.ElementTree as ET

    import cv2

    for svg, sheet in zip(svgs, result.sheets):
        root = ET.parse(svg).getroot()
        assert root.get("width") == "1000mm" and root.get("height") == "1600mm"
        ns = "{http://www.w3.org/2000/svg}"
        assert len(root.findall(f".//{ns}g[@id='CUT_OUTER']/{ns}polygon")) == len(sheet.placements)
    img = cv2.imdecode(np.frombuffer(pngs[0].read_bytes(), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[:2] == (800, 500)


def test_router_writes_drill_points_and_knife_plain_circles(tmp_path):
    parts = small_set(seed=13, n=4)
    result = nest(parts, SheetSpec(), max_evaluations=400)
    write_cut_files(parts, result, Cutter("router", tool_diameter=6.0), tmp_path / "r", formats=("dxf",))
    write_cut_files(parts, result, Cutter("knife"), tmp_path / "k", formats=("dxf",))
    holes = sum(len(p.holes) for p in parts)
    r = [ezdxf.readfile(p) for p in sorted((tmp_path / "r").glob("*.dxf"))]
    k = [ezdxf.readfile(p) for p in sorted((tmp_path / "k").glob("*.dxf"))]
    assert sum(len(d.modelspace().query("POINT[layer=='DRILL']")) for d in r) == holes
    assert sum(len(d.modelspace().query("CIRCLE")) for d in r) == 0
    assert sum(len(d.modelspace().query("CIRCLE")) for d in k) == holes


def test_kerf_offset_grows_outlines_and_shrinks_holes(tmp_path):
    parts = small_set(seed=14, n=3)
    result = nest(parts, SheetSpec(kerf=0.3), max_evaluations=300)
    cutter = Cutter("laser", kerf=0.3)
    write_cut_files(parts, result, cutter, tmp_path, formats=("dxf",), kerf_offset=True)
    doc = ezdxf.readfile(sorted(tmp_path.glob("*.dxf"))[0])
    assert "CUT_OUTER_KERF0.3" in [lay.dxf.name for lay in doc.layers]
    radii = {round(c.dxf.radius, 4) for c in doc.modelspace().query("CIRCLE")}
    assert radii == {round(4.1 / 2 - 0.15, 4)}


def test_machine_estimates_and_bom(job):
    from occa_build.fabrication.cutfiles import drawings

    parts, result, cutter, _, _ = job
    ds = drawings(parts, result, cutter)
    times = [sheet_time(d, cutter) for d in ds]
    for t, sheet in zip(times, result.sheets):
        ids = {pl.part_id for pl in sheet.placements}
        on = [p for p in parts if p.id in ids]
        per = sum(Polygon(p.outline).length for p in on)
        assert t.lengths["CUT_OUTER"] == pytest.approx(per, rel=1e-6)
        circ = sum(np.pi * np.sum(p.hole_diameter) for p in on)
        assert t.lengths["CUT_INNER"] == pytest.approx(circ, rel=1e-6)
        assert t.pierces == len(on) + sum(len(p.holes) + len(p.engraving) for p in on)
        assert t.seconds > t.lengths["CUT_OUTER"] / cutter.cut_speed
    use = material_use(result, find_material("PETG"), 3.0)
    assert sum(u.sheets for u in use) == len(result.sheets)
    for u in use:
        assert u.sheet_mass_kg == pytest.approx(u.sheet_area_m2 * 0.003 * 1270.0, rel=1e-3)
    text = bom_csv(bom_rows(parts, result))
    lines = text.splitlines()
    assert lines[0].startswith("id,colour,group") and len(lines) == len(parts) + 1
    assert text == bom_csv(bom_rows(parts, result))


def _ezdxf_text(drawing) -> str:
    """The sheet's entities added one by one through ezdxf's own API, and exported by ezdxf."""
    import io

    from occa_build.fabrication.cutfiles import _register_classes_in_order, document

    doc = document(drawing)
    msp = doc.modelspace()
    for e in drawing.entities:
        attribs = {"layer": drawing.layer_name(e.layer)}
        if e.kind == "poly":
            msp.add_lwpolyline(e.points.tolist(), format="xy", close=e.closed, dxfattribs=attribs)
        elif e.kind == "circle":
            msp.add_circle(tuple(e.points[0]), e.radius, dxfattribs=attribs)
        else:
            msp.add_point(tuple(e.points[0]), dxfattribs=attribs)
    _register_classes_in_order(doc)
    stream = io.StringIO()
    doc.write(stream)
    return stream.getvalue()


def test_dxf_text_is_what_ezdxf_writes_for_the_same_entities(job, monkeypatch):
    """The entities are written without ezdxf's entity objects (five times faster); the file must
    be the one ezdxf exports from them, handles included: laser circles, a router's drill points,
    open and closed polylines, kerf-suffixed layers."""
    from occa_build.fabrication.cutfiles import _dxf_text, drawings

    parts, result, cutter = job[:3]
    router = Cutter("router", tool_diameter=6.0)
    sheets = (drawings(parts, result, cutter) + drawings(parts, result, router)[:2]
              + drawings(parts, result, cutter, kerf_offset=True)[:1])
    kinds = {(e.kind, e.closed) for d in sheets for e in d.entities}
    assert kinds == {("poly", True), ("poly", False), ("circle", True), ("point", False)}
    assert any(d.layer_suffix for d in sheets)
    monkeypatch.setattr(ezdxf.options, "write_fixed_meta_data_for_testing", True)
    for d in sheets:
        assert _dxf_text(d) == _ezdxf_text(d), d.index


def test_dxf_bytes_do_not_depend_on_the_hash_seed(tmp_path):
    """ezdxf iterates a set when it adds CLASSES; the bytes must still match across processes."""
    import os
    import subprocess
    import sys

    script = (
        "import hashlib, sys; sys.path.insert(0, %r);"
        "from synthparts import small_set;"
        "from occa_build.fabrication.cutfiles import drawings, dxf_bytes;"
        "from occa_build.fabrication.materials import Cutter;"
        "from occa_build.fabrication.nesting import SheetSpec, nest;"
        "parts = small_set(); res = nest(parts, SheetSpec(time_budget=0.2));"
        "print(hashlib.sha256(b''.join(dxf_bytes(d) for d in drawings(parts, res, Cutter()))).hexdigest())"
    ) % os.path.dirname(__file__)
    digests = {subprocess.run([sys.executable, "-c", script], env={**os.environ, "PYTHONHASHSEED": str(seed)},
                              capture_output=True, text=True, check=True).stdout for seed in range(1, 9)}
    assert len(digests) == 1
