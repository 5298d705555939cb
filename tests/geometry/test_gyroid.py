"""The gyroid patch: one srs labyrinth, three-valent junctions, open ends on the box faces, tiling."""

import networkx as nx
import numpy as np
import pytest
from scipy.spatial import cKDTree

from occa_build.geometry.quadmesh import boundary_loops, check_manifold, euler_characteristic, valence
from occa_build.geometry.relax import relax_minimal, relax_springs
from occa_build.geometry.subdivision import refine_strips
from occa_build.geometry.topologies import gyroid, srs_counts, srs_network
from occa_build.spec import Gyroid

CELLS = [(1, 1, 1), (2, 1, 1), (1, 2, 3), (2, 2, 2)]


@pytest.mark.parametrize("cells", CELLS)
def test_srs_network_is_the_laves_graph_cut_at_the_box(cells):
    a = 1000.0
    nodes, branches, stub = srs_network(a, cells)
    n_nodes = 8 * int(np.prod(cells))
    degree = np.bincount(branches.reshape(-1), minlength=len(nodes))
    assert (degree[:n_nodes] == 3).all() and (degree[n_nodes:] == 1).all()
    length = np.linalg.norm(nodes[branches[:, 1]] - nodes[branches[:, 0]], axis=1)
    edge = a * np.sqrt(2.0) / 4.0
    assert np.allclose(length[~stub], edge) and np.allclose(length[stub], edge / 2)
    # the three legs of every junction are coplanar at 120 degrees (srs is the planar-trivalent net)
    for v in range(n_nodes):
        legs = [nodes[j if i == v else i] - nodes[v] for i, j in branches if v in (i, j)]
        u = np.array(legs) / np.linalg.norm(legs, axis=1, keepdims=True)
        assert np.allclose(u @ u.T - np.eye(3) * 1.5, -0.5)
    half = 0.5 * a * np.asarray(cells)
    ends = nodes[branches[stub, 1]]
    assert np.isclose(np.abs(ends), half).any(axis=1).all()
    assert (np.abs(nodes) <= half + 1e-9).all()
    graph = nx.Graph(branches.tolist())
    assert nx.is_connected(graph)
    assert srs_counts(cells) == (int((~stub).sum()), int(stub.sum()))


def test_srs_cycles_are_ten_rings():
    """The girth of the srs net is 10: its shortest cycles are the decagons of the Laves graph."""
    nodes, branches, stub = srs_network(1.0, (3, 3, 3))
    assert nx.girth(nx.Graph(branches[~stub].tolist())) == 10


def test_neighbouring_patches_share_their_open_rings():
    """A patch and the same patch one box further along x meet ring for ring on the shared face."""
    a = 1200.0
    base = gyroid(a, 220.0, (1, 1, 1))
    loops = [base.mesh.vertices[c.vertices] for c in base.curves]
    centres = np.array([c.centre for c in base.curves])
    plus = np.flatnonzero(np.isclose(centres[:, 0], a / 2))
    minus = np.flatnonzero(np.isclose(centres[:, 0], -a / 2))
    assert len(plus) == len(minus) > 0
    for i in plus:
        j = minus[np.argmin(np.linalg.norm(centres[minus] + [a, 0, 0] - centres[i], axis=1))]
        shifted = loops[j] + [a, 0, 0]
        d, _ = cKDTree(shifted).query(loops[i])
        assert d.max() < 1e-6 * a


@pytest.mark.parametrize("cells", CELLS)
def test_gyroid_mesh_counts_and_even_valence(cells):
    base = gyroid(1200.0, 220.0, cells)
    m = base.mesh
    check_manifold(m.faces)
    nodes, branches, stub = srs_network(1200.0, cells)
    assert m.n_faces == Gyroid(cells=cells).base_faces()
    assert len(boundary_loops(m.faces)) == int(stub.sum())
    # the surface of a thickened graph with b open ends: chi = 2 - 2 * (cycle rank) - b
    rank = len(branches) - len(nodes) + 1
    assert euler_characteristic(m.faces) == 2 - 2 * rank - int(stub.sum())
    refined = refine_strips(base).mesh
    assert (valence(refined.faces, refined.n_vertices) % 2 == 0).all()


def test_gyroid_cell_relaxes_to_a_minimal_surface():
    base = refine_strips(gyroid())
    m = base.mesh
    start = m.with_vertices(relax_springs(m)[0])
    x, info = relax_minimal(start, tangential_weight=0.0)
    assert info.converged and info.max_curvature < 1e-6
    assert info.area < np.linalg.norm(np.cross(*(lambda p: (p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]))(start.vertices[m.faces])), axis=1).sum() / 2
    assert np.array_equal(x[m.fixed], m.vertices[m.fixed])


def test_tangential_fairing_evens_the_gyroid_strips():
    """Fairing moves only regular vertices, so it converges at the three-legged junctions and
    makes the strips more even than the area alone leaves them."""
    m = refine_strips(gyroid()).mesh
    start = m.with_vertices(relax_springs(m)[0])
    _, plain = relax_minimal(start, tangential_weight=0.0)
    _, faired = relax_minimal(start, tangential_weight=0.5)
    assert plain.converged and faired.converged and faired.max_curvature < 1e-6
    (f0, f1), (p0, p1) = faired.strip_width_variation, plain.strip_width_variation
    assert f0 <= p0 and f1 < 0.5 * p1


def test_gyroid_spec_refuses_overlapping_tubes():
    with pytest.raises(ValueError, match="below 0.3 x cell"):
        Gyroid(cell=1000.0, radius=320.0)
    with pytest.raises(ValueError):
        Gyroid(cells=(0, 1, 1))
