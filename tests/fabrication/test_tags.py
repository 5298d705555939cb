"""Tags, single-stroke engraving, hole labels, SVG previews and the layered GLB."""

import io
import re
from functools import lru_cache

import numpy as np
import pytest
import shapely

from occa_build.geometry import topologies
from occa_build.geometry.relax import relax_minimal
from occa_build.fabrication.fabricate import FabParams, fabricate
from occa_build.fabrication.font import GLYPHS, text_polylines, text_width
from occa_build.fabrication.glb import layers_glb
from occa_build.fabrication.previews import part_svg
from occa_build.fabrication.tags import strip_tags


@lru_cache(maxsize=None)
def build(width: float = 1000.0, height: float = 1600.0):
    base = topologies.catenoid(300.0, 240.0, 24, 4)
    x, _ = relax_minimal(base.mesh)
    return fabricate(x, base.mesh.faces, FabParams(bay=(width - 20.0, height - 20.0)))


def test_tags_are_unique_padded_and_in_strip_order():
    fab = build()
    n_in = fab.counts["strips.inner"]
    n_out = fab.counts["strips.outer"]
    assert len(set(fab.tags)) == len(fab.tags)
    w_in, w_out = len(str(n_in)), len(str(n_out))
    assert fab.tags[:n_in] == tuple(f"B-{i + 1:0{w_in}d}" for i in range(n_in))
    assert fab.tags[n_in:] == tuple(f"W-{i + 1:0{w_out}d}" for i in range(n_out))
    ids = [p.id for p in fab.parts]
    assert len(set(ids)) == len(ids)
    for g, pid in zip(fab.segments, ids):
        base = fab.tags[g.strip]
        assert pid == (base if g.count == 1 else base + "abcdefghijklmnopqrstuvwxyz"[g.index])
    assert strip_tags(fab.strips, "k", "p")[0].startswith("K-")
    with pytest.raises(Exception, match="differ"):
        strip_tags(fab.strips, "W", "W")


def test_engraving_stays_inside_and_clear_of_holes():
    fab = build()
    for p in fab.parts:
        assert p.engraving, p.id
        poly = shapely.Polygon(p.outline)
        pts = np.concatenate(p.engraving)
        assert all(poly.contains(shapely.Point(q)) for q in pts)
        assert shapely.distance(poly.exterior, shapely.MultiPoint(pts)) >= 1.0 - 1e-6
        if len(p.holes):
            d = np.linalg.norm(pts[:, None] - p.holes[None], axis=2) - 0.5 * p.hole_diameter[None]
            assert d.min() >= 1.0 - 1e-6, p.id
    assert fab.counts["engraving.omitted"] == 0


def test_hole_labels_name_the_crossing_part_both_ways():
    fab = build()
    ids = [p.id for p in fab.parts]
    number = {pid: pid.split("-", 1)[1] for pid in ids}
    nf = int((fab.rivets.kind == 0).sum())
    owner = {}
    for i, (p, u) in enumerate(zip(fab.parts, fab.unfolds)):
        tri, _ = u.locate(p.holes)
        body = ~u.tab[tri // 2]
        for r in p.hole_rivets[body & (p.hole_rivets < nf)].tolist():
            owner[(r, p.colour)] = i
    for i, (p, labels) in enumerate(zip(fab.parts, fab.hole_labels)):
        assert len(labels) == len(p.holes)
        for r, lab in zip(p.hole_rivets.tolist(), labels):
            if r >= nf:
                assert lab == ""
                continue
            other = owner[(r, "outer" if p.colour == "inner" else "inner")]
            assert lab.split(".")[0] == number[ids[other]]


def test_font_is_single_stroke_and_reads_unmirrored():
    for ch in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ-.>":
        assert ch in GLYPHS and all(s.ndim == 2 and s.shape[1] == 2 for s in GLYPHS[ch])
    (stroke,) = text_polylines("L", 6.0)
    assert np.allclose(stroke[0], [0, 6]) and stroke[-1][0] > stroke[0][0]  # foot points right: not mirrored
    up = text_polylines("L", 6.0, direction=(0.0, 1.0))[0]
    assert np.allclose(up[0], [-6, 0])  # turned 90 degrees counter-clockwise
    pts = np.concatenate(text_polylines("W-112a", 5.0))
    assert pts[:, 0].max() == pytest.approx(text_width("W-112a", 5.0))
    with pytest.raises(ValueError, match="glyph"):
        text_polylines("é", 5.0)


def test_previews_are_deterministic_svg_without_text():
    a, b = build(), build.__wrapped__()
    for p, q in zip(a.parts, b.parts):
        sa, sb = part_svg(p), part_svg(q)
        assert sa == sb
        assert b"<text" not in sa and sa.startswith(b"<?xml")
        assert sa.count(b"<circle") == len(p.holes)
        assert re.search(rb'<polygon points="[-\d., ]+"', sa)


def test_layers_glb_is_deterministic_and_has_both_layers_and_rivets():
    import trimesh

    fab = build()
    g1 = layers_glb(fab.parts, fab.unfolds, fab.rivets, 3.0, 2.0)
    g2 = layers_glb(fab.parts, fab.unfolds, fab.rivets, 3.0, 2.0)
    assert g1 == g2 and g1[:4] == b"glTF"
    scene = trimesh.load(io.BytesIO(g1), file_type="glb")
    assert set(scene.geometry) == {"inner", "outer", "rivets"}
    inner, outer = scene.geometry["inner"], scene.geometry["outer"]
    r_in = np.linalg.norm(inner.vertices[:, :2], axis=1).mean()
    r_out = np.linalg.norm(outer.vertices[:, :2], axis=1).mean()
    assert r_in < r_out  # black layer inside the white one


def test_counts_have_the_documented_keys():
    c = build().counts
    for k in ("strips.inner", "strips.outer", "strips.inner_closed", "strips.outer_open", "rivets", "parts",
              "splices", "closure_tabs", "singular_vertices", "holes"):
        assert isinstance(c[k], int)
    assert c["holes"] == sum(len(p.holes) for p in build().parts)
