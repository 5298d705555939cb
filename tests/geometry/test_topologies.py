"""Topology generators: counts, manifoldness, even valence, strip families, exact boundaries."""

import numpy as np
import pytest

from occa_build.geometry.pipes import pipe_network
from occa_build.geometry.quadmesh import boundary_loops, check_manifold, euler_characteristic, strips, valence
from occa_build.geometry.subdivision import catmull_clark, refine_strips
from occa_build.geometry.topologies import coaxial_rings, four_leg_node, occa, occa_network, six_leg_node


def test_occa_network_matches_the_paper():
    nodes, branches = occa_network()
    degree = np.bincount(np.asarray(branches).reshape(-1))
    assert len(branches) == 21
    assert (degree == 4).sum() == 7 and (degree == 1).sum() == 14
    ring = nodes[:5]
    sides = np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1)
    assert np.allclose(sides, sides[0])
    # every ring node's legs meet at dodecahedral angles (108 deg between a ring edge and a vertical leg)
    d1 = (nodes[1] - nodes[0]) / np.linalg.norm(nodes[1] - nodes[0])
    for i, j in branches:
        if i == 0 and j >= 5:
            d = (nodes[j] - nodes[0]) / np.linalg.norm(nodes[j] - nodes[0])
            assert np.degrees(np.arccos(d @ d1)) == pytest.approx(108.0)
    extent = nodes.max(axis=0) - nodes.min(axis=0)
    assert 2000 < extent.max() < 6000  # millimetres: a room-sized installation


def test_occa_refined_counts_strips_and_even_valence():
    base = refine_strips(occa())
    m = base.mesh
    check_manifold(m.faces)
    assert m.n_faces == 21 * 64 == 1344
    assert (valence(m.faces, m.n_vertices) % 2 == 0).all()
    assert len(boundary_loops(m.faces)) == 14
    inner = strips(m.faces, 1)
    outer = strips(m.faces, 0)
    assert len(inner) == 84 and all(closed for _, closed in inner)
    assert len(outer) == 112 and not any(closed for _, closed in outer)
    assert sum(len(f) for f, _ in outer) == sum(len(f) for f, _ in inner) == 1344
    for c in base.curves:
        p = m.vertices[c.vertices]
        assert len(p) == 16
        d = p - c.centre
        assert np.allclose(d @ c.normal, 0.0, atol=1e-9)
        assert np.allclose(np.linalg.norm(d, axis=1), c.radius, rtol=1e-12)


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_planar_star_junction_adds_no_faces_and_poles_get_2k(k):
    ang = 2 * np.pi * np.arange(k) / k
    nodes = np.concatenate([[[0, 0, 0]], 1000 * np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)])
    base = pipe_network(nodes, [(0, i + 1) for i in range(k)], 200.0, sides=8, segments=3)
    m = base.mesh
    check_manifold(m.faces)
    assert m.n_faces == k * 8 * 3
    assert euler_characteristic(m.faces) == 2 - k  # sphere with k holes
    val = valence(m.faces, m.n_vertices)
    interior = ~m.fixed
    counts = dict(zip(*np.unique(val[interior], return_counts=True)))
    if k == 2:
        assert set(counts) == {4}
    else:
        assert counts[2 * k] == 2 and set(counts) == {4, 2 * k}
    # outward normals: quads face away from the branch they sit on
    c = m.vertices[m.faces].mean(axis=1)
    p = m.vertices[m.faces]
    nrm = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    far = np.linalg.norm(c, axis=1) > 400  # away from the junction, on one branch
    branch_dir = nodes[1:][np.argmax(c[:, :2] @ nodes[1:, :2].T, axis=1)]
    u = branch_dir / np.linalg.norm(branch_dir, axis=1, keepdims=True)
    off = c - np.einsum("ij,ij->i", c, u)[:, None] * u  # from the branch axis to the face
    assert (np.einsum("ij,ij->i", nrm[far], off[far]) > 0).all()


def test_pipe_network_rejects_bad_input():
    nodes = np.array([[0, 0, 0], [100, 0, 0], [0, 100, 0]], float)
    with pytest.raises(ValueError, match="even"):
        pipe_network(nodes, [(0, 1), (0, 2)], 10.0, sides=7)
    with pytest.raises(ValueError, match="no branch"):
        pipe_network(nodes, [(0, 1)], 10.0)
    with pytest.raises(ValueError, match="too short"):
        pipe_network(nodes, [(0, 1), (0, 2)], 150.0)


@pytest.mark.parametrize("fn, faces", [(four_leg_node, 12), (six_leg_node, 24)])
@pytest.mark.parametrize("boundary", ["polygon", "circle"])
def test_polyhedral_nodes(fn, faces, boundary):
    base = fn(boundary=boundary)
    m = base.mesh
    check_manifold(m.faces)
    assert m.n_faces == faces
    val = valence(m.faces, m.n_vertices)
    assert (val % 2 == 0).all()
    assert set(val[m.fixed]) == {2} and set(val[~m.fixed]) == {6}
    fine = catmull_clark(catmull_clark(base))
    for c in fine.curves:
        p = fine.mesh.vertices[c.vertices]
        if c.kind == "circle":
            assert np.allclose(np.linalg.norm(p - c.centre, axis=1), c.radius, rtol=1e-12)
        else:  # corners pinned, everything else on the original polygon's edges
            assert np.allclose(fine.mesh.vertices[c.corners], base.mesh.vertices[c.corners])
            assert np.allclose(c.project(p), p, atol=1e-9)


def test_coaxial_rings_three_rings_fixed():
    base = coaxial_rings([(-1.0, 1.0), (0.0, 0.8), (1.0, 1.2)], 12, 3)
    assert len(base.curves) == 3
    assert base.mesh.fixed.sum() == 36
    assert base.mesh.n_faces == 12 * 6


def _corner_angles(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 4) interior corner angles in degrees."""
    p = x[faces]
    a = np.roll(p, 1, axis=1) - p
    b = np.roll(p, -1, axis=1) - p
    c = np.einsum("fkj,fkj->fk", a, b) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


@pytest.mark.parametrize("radius", [450.0, 550.0, 650.0])
def test_occa_junctions_are_fair_quads(radius):
    # non-planar four-legged nodes: no sliver or folded quads (a folded quad's two triangulations
    # cover much more area than its vector area)
    from occa_build.geometry.laplacian import corner_cotangents, face_vector_areas, quad_triangles

    m = refine_strips(occa(radius=radius)).mesh
    assert _corner_angles(m.vertices, m.faces).min() > 20.0
    _, dbl = corner_cotangents(m.vertices, quad_triangles(m.faces))
    covered = dbl.reshape(-1, 4).sum(axis=1) / 4.0
    assert (covered / np.linalg.norm(face_vector_areas(m.vertices, m.faces), axis=1)).max() < 1.3
