"""The whole catenoid build read back with independent readers: DXF (ezdxf + shapely), BOM, report."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from conftest import ROOT
from occa_build import driver, tasks
from occa_build.engine.store import Store
from occa_build.load import load


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("catenoid")
    loaded = load(ROOT / "projects" / "catenoid.toml")
    out = tmp / "out"
    driver.build_project(loaded, tasks.graph(), Store(tmp / "cache"), out)
    return out


def test_dxf_read_back_every_part_once_inside_and_apart(built):
    import ezdxf
    from shapely.geometry import Polygon, box

    spec = load(ROOT / "projects" / "catenoid.toml").spec
    report = json.loads((built / "report.json").read_text())
    bom = list(csv.DictReader(io.StringIO((built / "bom.csv").read_text())))
    dxfs = sorted((built / "cut").glob("*.dxf"))
    assert len(dxfs) == report["sheets"] >= 1
    outlines, circles = [], 0
    for path in dxfs:
        doc = ezdxf.readfile(path)
        assert doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
        assert doc.dxfversion == "AC1024"  # R2010
        auditor = doc.audit()
        assert not auditor.has_errors and not auditor.has_fixes
        msp = doc.modelspace()
        assert not list(msp.query("SPLINE TEXT MTEXT"))
        sheet_polys = []
        for e in msp.query("LWPOLYLINE"):
            if e.dxf.layer.startswith("CUT_OUTER"):
                assert e.closed
                poly = Polygon([p[:2] for p in e.get_points()])
                assert poly.is_valid
                sheet_polys.append(poly)
        circles += len(msp.query("CIRCLE"))
        usable = box(spec.sheet.margin, spec.sheet.margin, spec.sheet.width - spec.sheet.margin,
                     spec.sheet.height - spec.sheet.margin)
        for poly in sheet_polys:
            assert usable.buffer(1e-6).contains(poly)
        for i, a in enumerate(sheet_polys):
            for b in sheet_polys[i + 1:]:
                assert a.distance(b) >= spec.sheet.spacing - 1e-6
        outlines += sheet_polys
    assert len(outlines) == len(bom) == report["parts"]  # every part exactly once
    assert all(row["sheet"] for row in bom)
    assert circles == report["holes"] == 2 * report["rivets"] + report["fabrication"]["counts"]["rivets.three_sheet"]


def test_report_has_the_counts_the_lab_needs(built):
    r = json.loads((built / "report.json").read_text())
    for key in ("rivets", "parts", "splices", "closure_tabs", "singular_vertices", "sheets", "utilization"):
        assert key in r
    assert set(r["strips"]) >= {"inner", "outer", "inner_closed", "outer_open"}
    assert r["strips"]["inner"] == r["strips"]["inner_closed"] == 8  # one ring per row of quads
    assert r["strips"]["outer"] == r["strips"]["outer_open"] == 32  # one strip per column
    assert r["rivets"] == 32 * 8 + r["fabrication"]["counts"]["rivets.lap"]
    assert 0 < r["utilization"] <= 1
    per_colour = r["nesting"]["material"]["per_colour"]
    assert {c["colour"] for c in per_colour} == {"inner", "outer"}
    assert r["cutting"]["machine_minutes"] > 0


def test_sheet_size_change_reruns_only_nesting_and_what_follows(tmp_path):
    from occa_build.engine.run import build

    from test_tasks import quick

    spec = quick(load(ROOT / "projects" / "catenoid.toml").spec)
    g = tasks.graph()
    store = Store(tmp_path / "cache")
    first = build(g, spec, store, inputs_root=ROOT / "projects")
    wider = spec.model_copy(update={"sheet": spec.sheet.model_copy(update={"width": 1100.0})})
    second = build(g, wider, store, inputs_root=ROOT / "projects")
    ran = set(second.ran())
    nests = {"nest_inner", "nest_outer"}
    assert nests | {"nesting", "cutfiles"} <= ran
    assert ran <= nests | g.dependants("nest_inner") | g.dependants("nest_outer")  # parts: cut to the bay
    assert "guide_main" not in ran and {"guide_appendix", "guide"} <= ran  # the sheets are in the appendix
    # a smaller bay (on a smaller sheet) splits the rings: then the parts must change
    small = spec.model_copy(update={"sheet": spec.sheet.model_copy(update={"width": 500.0, "height": 500.0}),
                                    "cutter": spec.cutter.model_copy(update={"bay": (480.0, 480.0)})})
    third = build(g, small, store, inputs_root=ROOT / "projects")
    assert {"splices", "fabrication", "nesting"} <= set(third.ran())
    assert third.records["fabrication"].output != first.records["fabrication"].output


def test_guide_pdf_reads_back_with_the_report_totals(built):
    from pypdf import PdfReader

    report = json.loads((built / "report.json").read_text())
    pdf = PdfReader(built / "guide" / "guide.pdf")
    assert len(pdf.pages) == report["guide"]["pages"]
    text = "\n".join(page.extract_text() for page in pdf.pages)
    crossing = report["rivets"] - report["fabrication"]["counts"]["rivets.lap"]
    assert report["assembly"]["rivets"] == crossing
    assert f"Rivets in total {report['rivets']}" in text  # crossing rivets and the tab/splice rivets
    steps, strips = report["steps"], report["strips"]
    placed = [tag for st in steps for tag in st["strips"]]
    assert len(placed) == len(set(placed)) == strips["inner"] + strips["outer"]  # each strip in one step
    in_groups = sum(st["rivets"] for st in steps)
    joins = sum(j["rivets"] for j in report["assembly"]["joins"])
    assert in_groups + joins == crossing == sum(g["rivets"] for g in report["groups"]) + report["assembly"]["join_rivets"]
    assert len(report["groups"]) == 2 and len(report["assembly"]["hanging_points"]) == 3
    loads = [h["load_kg"] for h in report["assembly"]["hanging_points"]]
    assert min(loads) >= 0 and sum(loads) == pytest.approx(sum(g["mass_kg"] for g in report["groups"]), rel=1e-2)
    assert b"<script" not in (built / "guide" / "guide.html").read_bytes()
