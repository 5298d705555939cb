"""Strip extraction: analytic counts, partition of the faces, rails, singular vertices, Occa."""

import numpy as np
import pytest

from occa_build.geometry import subdivision, topologies
from occa_build.geometry.relax import relax_minimal
from occa_build.fabrication.strips import StripError, extract_strips


def relaxed(base):
    x, info = relax_minimal(base.mesh)
    assert info.converged
    return x, base.mesh.faces


def check_partition(ss, faces):
    """Every face in exactly one inner and one outer strip; rails reproduce each face."""
    nf = len(faces)
    for colour in ("inner", "outer"):
        cover = np.concatenate([s.faces for s in ss.strips if s.colour == colour])
        assert np.array_equal(np.sort(cover), np.arange(nf))
    for i, s in enumerate(ss.strips):
        assert len(s.left) == len(s.right) == s.n_quads + 1
        if s.closed:
            assert s.left[0] == s.left[-1] and s.right[0] == s.right[-1]
        for k, f in enumerate(s.faces):
            quad = [s.left[k], s.right[k], s.right[k + 1], s.left[k + 1]]
            c = faces[f].tolist()
            j = c.index(quad[0])
            assert c[j:] + c[:j] == quad  # same cyclic order: CCW seen from outside
            assert s.exits[k] % 2 == s.family
        col = 0 if s.colour == "inner" else 1
        assert np.all(ss.face_strip[s.faces, col] == i)
        assert np.array_equal(ss.face_position[s.faces, col], np.arange(s.n_quads))


def test_catenoid_rings_are_inner_and_axial_strips_outer():
    around, along = 20, 5
    x, f = relaxed(topologies.catenoid(300.0, 200.0, around, along))
    ss = extract_strips(x, f)
    inner = [s for s in ss.strips if s.colour == "inner"]
    outer = [s for s in ss.strips if s.colour == "outer"]
    assert len(inner) == along and all(s.closed and s.n_quads == around for s in inner)
    assert len(outer) == around and all(not s.closed and s.n_quads == along for s in outer)
    assert all(s.ends == ("boundary", "boundary") for s in outer)
    assert not ss.singular and not ss.breaks
    check_partition(ss, f)


def test_inner_family_can_be_chosen_by_edge_pair():
    x, f = relaxed(topologies.catenoid(300.0, 200.0, 12, 3))
    a = extract_strips(x, f, inner="edges-0-2")
    b = extract_strips(x, f, inner="edges-1-3")
    assert a.inner_family == 0 and b.inner_family == 1
    assert all(not s.closed for s in a.strips if s.colour == "inner")
    assert all(s.closed for s in b.strips if s.colour == "inner")
    with pytest.raises(StripError, match="strips.inner"):
        extract_strips(x, f, inner="diagonal")


@pytest.mark.parametrize(
    "make, legs, poly",
    [(lambda: topologies.four_leg_node(1000.0), 4, 3), (lambda: topologies.six_leg_node(1000.0), 6, 4)],
)
def test_nodes_give_consistent_strips(make, legs, poly):
    base = subdivision.catmull_clark(make())
    x, f = relaxed(base)
    ss = extract_strips(x, f)
    n_edges = legs * poly // 2  # edges of the central polyhedron, each crossed by one open strip per level
    inner = [s for s in ss.strips if s.colour == "inner"]
    outer = [s for s in ss.strips if s.colour == "outer"]
    assert len(inner) == 2 * legs and all(s.closed and s.n_quads == 2 * poly for s in inner)
    assert len(outer) == 2 * n_edges and all(not s.closed and s.n_quads == 4 for s in outer)
    check_partition(ss, f)


def fan(k: int, lift: float = 0.3):
    """k quads around one interior vertex (valence k), boundary all round."""
    c = np.array([[0.0, 0.0, lift]])
    a = 2 * np.pi * np.arange(k) / k
    mids = np.stack([np.cos(a), np.sin(a), np.zeros(k)], 1) * 100.0
    b = a + np.pi / k
    outer = np.stack([np.cos(b), np.sin(b), np.zeros(k)], 1) * 150.0
    v = np.concatenate([c, mids, outer])
    i = np.arange(k)
    faces = np.stack([np.zeros(k, int), 1 + i, 1 + k + i, 1 + (i + 1) % k], 1)
    return v, faces


@pytest.mark.parametrize("k", [3, 5])
def test_odd_valence_vertex_is_reported_and_raises(k):
    from occa_build.geometry.curves import Base
    from occa_build.geometry.quadmesh import QuadMesh

    v, f = fan(k)
    base = subdivision.catmull_clark(Base(QuadMesh(v, f)))
    v, f = base.mesh.vertices, base.mesh.faces
    with pytest.raises(StripError, match=r"vertex 0 \(valence %d\)" % k) as err:
        extract_strips(v, f)
    assert "allow_discontinuous" in str(err.value) and "\n" not in str(err.value)
    assert [s.vertex for s in err.value.singular] == [0]
    ss = extract_strips(v, f, allow_discontinuous=True)
    (sv,) = ss.singular
    assert sv.vertex == 0 and sv.valence == k and np.allclose(sv.position, v[0])
    broken = {s for b in ss.breaks for s in b.strips}
    assert broken and set(sv.strips) == broken
    assert any("break" in s.ends for s in ss.strips)
    check_partition(ss, f)
    from occa_build.fabrication.fabricate import FabParams, fabricate

    fab = fabricate(4 * v, f, FabParams(allow_discontinuous=True))
    assert fab.counts["singular_vertices"] == 1 and fab.counts["rivets.crossing"] == len(f)


def test_clashing_corner_order_without_odd_vertices_is_reported():
    x, f = relaxed(topologies.catenoid(300.0, 200.0, 8, 3))
    g = f.copy()
    g[13] = np.roll(g[13], 1)  # a face of the middle row: all four edges clash
    with pytest.raises(StripError, match="corner order"):
        extract_strips(x, g)
    ss = extract_strips(x, g, allow_discontinuous=True)
    assert len(ss.breaks) == 4 and not ss.singular
    check_partition(ss, g)


def test_strip_order_is_deterministic_and_by_height():
    x, f = relaxed(topologies.catenoid(300.0, 200.0, 16, 4))
    a, b = extract_strips(x, f), extract_strips(x.copy(), f.copy())
    for s, t in zip(a.strips, b.strips):
        assert np.array_equal(s.faces, t.faces) and np.array_equal(s.left, t.left)
    z = [x[f[s.faces]].mean(axis=(0, 1))[2] for s in a.strips if s.colour == "inner"]
    assert np.all(np.diff(z) > 0)


def test_open_strips_start_at_their_lower_end():
    x, f = relaxed(topologies.catenoid(300.0, 200.0, 12, 3))
    for s in extract_strips(x, f).strips:
        if not s.closed:
            a = 0.5 * (x[s.left[0]] + x[s.right[0]])
            b = 0.5 * (x[s.left[-1]] + x[s.right[-1]])
            assert a[2] <= b[2]


def test_occa_has_84_closed_rings_112_open_strips_and_1344_quads():
    if not hasattr(topologies, "occa"):
        pytest.skip("topologies.occa not available yet")
    mesh = subdivision.refine_strips(topologies.occa()).mesh
    ss = extract_strips(mesh.vertices, mesh.faces)
    inner = [s for s in ss.strips if s.colour == "inner"]
    outer = [s for s in ss.strips if s.colour == "outer"]
    assert mesh.n_faces == 21 * 64
    assert len(inner) == 84 and all(s.closed for s in inner)
    assert len(outer) == 112 and not any(s.closed for s in outer)
    assert not ss.singular
    check_partition(ss, mesh.faces)
