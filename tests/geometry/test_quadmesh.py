"""Quad mesh topology helpers and OBJ round trip."""

import time

import numpy as np
import pytest

from occa_build.geometry.meshio import obj_bytes, read_obj
from occa_build.geometry.quadmesh import (
    QuadMesh,
    boundary_loops,
    check_manifold,
    edges,
    euler_characteristic,
    face_adjacency,
    valence,
)
from occa_build.geometry.topologies import catenoid, from_obj


def grid(nx: int, ny: int) -> QuadMesh:
    """Planar nx x ny grid of unit quads, normals +z."""
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0))
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (j * (nx + 1) + i).ravel()
    return QuadMesh(v, np.stack([a, a + 1, a + nx + 2, a + nx + 1], axis=1))


def test_grid_counts_and_euler():
    m = grid(3, 2)
    e, inv = edges(m.faces)
    assert len(e) == 3 * 3 + 4 * 2  # horizontal + vertical edges
    assert inv.shape == (24,)
    assert euler_characteristic(m.faces) == 1  # a disc
    assert valence(m.faces, m.n_vertices).tolist()[:4] == [1, 2, 2, 1]


def test_cylinder_is_an_annulus_with_two_loops():
    m = catenoid(1.0, 1.0, 8, 3).mesh
    assert euler_characteristic(m.faces) == 0
    loops = boundary_loops(m.faces)
    assert sorted(len(loop) for loop in loops) == [8, 8]
    assert set(np.concatenate(loops).tolist()) == set(np.flatnonzero(m.fixed).tolist())


def test_face_adjacency_is_symmetric():
    m = catenoid(1.0, 1.0, 6, 4).mesh
    adj = face_adjacency(m.faces)
    assert (adj[:, [1, 3]] >= 0).all()  # around neighbours always exist
    assert (adj == -1).sum() == 2 * 6
    for f, row in enumerate(adj):
        for g in row[row >= 0]:
            assert f in adj[g]


def test_obj_round_trip_is_exact():
    m = catenoid(1.0, 0.7, 7, 3).mesh
    back = read_obj(obj_bytes(m))
    assert np.array_equal(back.vertices, m.vertices)
    assert np.array_equal(back.faces, m.faces)


def test_obj_accepts_slashes_and_negative_indices():
    data = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 -1/1\n"
    m = read_obj(data)
    assert m.faces.tolist() == [[0, 1, 2, 3]]


QUAD = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 0 0 -1\nv 1 0 -1\n"


@pytest.mark.parametrize(
    "body, words",
    [
        (b"f 1 2 3\n", ["line 9", "face 0", "3 corners"]),
        (b"f 1 2 3 4\nf 1 2 3 4 5\n", ["line 10", "face 1", "5 corners"]),
        (b"f 1 2 3 9\n", ["line 9", "not defined"]),
        (b"f 1 2 3 4\nf 2 1 5 6\nf 1 2 8 7\n", ["non-manifold edge", "3 faces", "lines [9, 10, 11]"]),
        (b"f 1 2 3 4\nf 1 2 6 5\n", ["same way", "lines 9 and 10"]),
        (b"f 1 2 2 4\n", ["line 9", "repeats"]),
        (b"v 1 x 2\nf 1 2 3 4\n", ["line 9", "bad vertex"]),
    ],
)
def test_obj_rejections_name_the_line(body, words):
    with pytest.raises(ValueError) as err:
        read_obj(QUAD + body)
    for w in words:
        assert w in str(err.value)


def test_from_obj_fixes_naked_edges_and_keeps_them():
    base = from_obj(obj_bytes(grid(3, 3)))
    assert base.mesh.fixed.sum() == 12
    assert len(base.curves) == 1 and base.curves[0].kind == "polyline"
    check_manifold(base.mesh.faces)


def test_million_faces_topology_is_fast():
    m = catenoid(1.0, 1.0, 1000, 1000).mesh
    t = time.perf_counter()
    e, _ = edges(m.faces)
    valence(m.faces, m.n_vertices)
    adj = face_adjacency(m.faces)
    elapsed = time.perf_counter() - t
    assert len(e) == 2 * 1000 * 1000 + 1000
    assert (adj >= 0).sum() == 4 * 10**6 - 2000
    assert elapsed < 5.0
