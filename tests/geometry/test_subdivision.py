"""Catmull-Clark and strip refinement: counts, exact boundaries, labelling, face budget."""

import numpy as np
import pytest

from occa_build.geometry.curves import Base
from occa_build.geometry.quadmesh import QuadMesh, check_manifold, edges, euler_characteristic
from occa_build.geometry.subdivision import catmull_clark, check_face_budget, refine_strips, subdivide
from occa_build.geometry.topologies import catenoid


def torus(n: int, m: int, big: float = 2.0, small: float = 0.7) -> QuadMesh:
    """Closed n x m quad torus."""
    u = 2 * np.pi * np.arange(n) / n
    w = 2 * np.pi * np.arange(m) / m
    uu, ww = np.meshgrid(u, w)
    r = big + small * np.cos(ww)
    v = np.stack([r * np.cos(uu), r * np.sin(uu), small * np.sin(ww)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m))
    a = j * n + i
    b = j * n + (i + 1) % n
    c = ((j + 1) % m) * n + (i + 1) % n
    d = ((j + 1) % m) * n + i
    return QuadMesh(v, np.stack([a, b, c, d], axis=-1).reshape(-1, 4))


def test_catmull_clark_counts_on_closed_mesh():
    m = torus(6, 5)
    e = len(edges(m.faces)[0])
    out = catmull_clark(Base(m)).mesh
    assert out.n_vertices == m.n_vertices + e + m.n_faces
    assert out.n_faces == 4 * m.n_faces
    assert euler_characteristic(out.faces) == euler_characteristic(m.faces) == 0
    check_manifold(out.faces)


def test_catmull_clark_regular_torus_points_follow_the_bspline_rule():
    # on a regular grid CC equals the tensor cubic B-spline: vertex point (1,6,1)/8 x (1,6,1)/8
    m = torus(8, 8, big=5.0, small=1.0)
    out = catmull_clark(Base(m)).mesh
    v = m.vertices.reshape(8, 8, 3)
    w = np.array([1.0, 6.0, 1.0]) / 8.0
    expect = sum(
        w[a] * w[b] * np.roll(np.roll(v, 1 - a, axis=0), 1 - b, axis=1) for a in range(3) for b in range(3)
    ).reshape(-1, 3)
    assert np.allclose(out.vertices[: m.n_vertices], expect, atol=1e-12)


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_catmull_clark_rings_stay_exact_circles(levels):
    base = catenoid(250.0, 200.0, 8, 2)
    for _ in range(levels):
        base = catmull_clark(base)
    v = base.mesh.vertices
    for c in base.curves:
        p = v[c.vertices]
        assert len(c.vertices) == 8 * 2**levels
        assert np.allclose(np.hypot(p[:, 0], p[:, 1]), 250.0, rtol=0, atol=1e-9 * 250)
        assert np.allclose(p[:, 2], c.centre[2], atol=1e-9)
        ang = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
        assert np.allclose(np.abs(np.diff(ang)), 2 * np.pi / len(p), atol=1e-9)
    assert set(np.flatnonzero(base.mesh.fixed)) == set(np.concatenate([c.vertices for c in base.curves]))


def test_uncreased_rule_would_shrink_but_crease_limit_matches_bspline():
    # before projection, a creased boundary vertex is (6v + v- + v+)/8: radius (3 + cos(2pi/n))/4
    base = catenoid(1.0, 1.0, 8, 2)
    n = 8
    expect = (3 + np.cos(2 * np.pi / n)) / 4
    v = base.mesh.vertices
    ring = base.curves[0].vertices
    raw = (6 * v[ring] + np.roll(v[ring], 1, 0) + np.roll(v[ring], -1, 0)) / 8
    assert np.allclose(np.hypot(raw[:, 0], raw[:, 1]), expect)
    assert expect < 1.0  # the shrinkage that projection removes


def test_refine_strips_doubles_around_and_keeps_labels():
    base = catenoid(1.0, 1.0, 8, 4)
    out = refine_strips(base)
    m = out.mesh
    assert m.n_faces == 2 * base.mesh.n_faces
    assert m.n_vertices == base.mesh.n_vertices + 8 * 5
    check_manifold(m.faces)
    p = m.vertices[m.faces]
    e0 = p[:, 1] - p[:, 0]
    e1 = p[:, 2] - p[:, 1]
    assert np.allclose(e0[:, 2], 0)  # edges 0/2 stay around the axis
    assert (np.abs(e1[:, 2]) > 0.1).all()  # edges 1/3 stay along it
    for c in out.curves:
        q = m.vertices[c.vertices]
        assert len(q) == 16
        assert np.allclose(np.hypot(q[:, 0], q[:, 1]), 1.0, atol=1e-12)


def test_refine_strips_rejects_inconsistent_labels():
    m = catenoid(1.0, 1.0, 4, 2).mesh
    f = m.faces.copy()
    f[0] = np.roll(f[0], 1)
    with pytest.raises(ValueError, match="not consistent"):
        refine_strips(Base(QuadMesh(m.vertices, f, m.fixed)))


def test_face_budget():
    assert check_face_budget(672, ["refine_strips", "catmull_clark"], 10**6) == 672 * 8
    with pytest.raises(ValueError, match=r"step 3 \(catmull_clark\) would make 1,376,256 faces"):
        check_face_budget(43008, ["catmull_clark", "refine_strips", "catmull_clark"], 10**6)
    with pytest.raises(ValueError, match="unknown subdivision step"):
        check_face_budget(10, ["loop"], 100)
    with pytest.raises(ValueError, match="budget"):
        subdivide(catenoid(1.0, 1.0, 8, 2), ["catmull_clark"] * 5, max_faces=1000)


def test_subdivision_is_deterministic():
    a = subdivide(catenoid(1.0, 1.0, 8, 2), ["refine_strips", "catmull_clark"])
    b = subdivide(catenoid(1.0, 1.0, 8, 2), ["refine_strips", "catmull_clark"])
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()
