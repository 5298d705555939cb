"""Rivets: one per quad, on the surface along the quad normal, joining its two strips; clearance."""

from functools import lru_cache

import numpy as np
import pytest

from occa_build.geometry import subdivision, topologies
from occa_build.geometry.relax import relax_minimal
from occa_build.fabrication.fabricate import FabParams, fabricate
from occa_build.fabrication.layers import face_diagonals, face_triangles
from occa_build.fabrication.rivets import ClearanceError, crossing_rivets, lap_fractions
from occa_build.fabrication.strips import extract_strips


@lru_cache(maxsize=None)
def node():
    base = subdivision.catmull_clark(topologies.six_leg_node(1000.0))
    x, info = relax_minimal(base.mesh)
    assert info.converged
    return x, base.mesh.faces


def test_one_rivet_per_quad_on_the_surface_along_the_normal():
    x, f = node()
    ss = extract_strips(x, f)
    diag = face_diagonals(x, f)
    rv = crossing_rivets(x, f, diag, ss)
    assert len(rv) == len(f) and np.array_equal(rv.face, np.arange(len(f)))
    p = x[f]
    normal = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(rv.axes, axis=1), 1.0)
    assert np.allclose(np.einsum("ij,ij->i", rv.axes, normal), 1.0)
    shift = rv.centres - p.mean(axis=1)
    assert np.allclose(np.cross(shift, rv.axes), 0.0, atol=1e-9)  # moved along the normal only
    tri = x[face_triangles(f, diag)]  # (F, 2, 3, 3): the centre lies on one of its quad's triangles
    on = []
    for k in range(2):
        a, b, c = tri[:, k, 0], tri[:, k, 1], tri[:, k, 2]
        n = np.cross(b - a, c - a)
        dist = np.abs(np.einsum("ij,ij->i", rv.centres - a, n)) / np.linalg.norm(n, axis=1)
        m = np.stack([b - a, c - a, n], axis=-1)
        uvw = np.linalg.solve(m, (rv.centres - a)[..., None])[..., 0]
        inside = (uvw[:, 0] >= -1e-9) & (uvw[:, 1] >= -1e-9) & (uvw[:, 0] + uvw[:, 1] <= 1 + 1e-9)
        on.append(inside & (dist < 1e-6))
    assert np.all(on[0] | on[1])


def test_rivets_know_their_strips_and_positions():
    x, f = node()
    ss = extract_strips(x, f)
    rv = crossing_rivets(x, f, face_diagonals(x, f), ss)
    for r in range(len(rv)):
        si, so = ss.strips[rv.inner_strip[r]], ss.strips[rv.outer_strip[r]]
        assert si.colour == "inner" and so.colour == "outer"
        assert si.faces[rv.inner_position[r]] == r and so.faces[rv.outer_position[r]] == r


def test_planar_quads_keep_their_centroid():
    base = topologies.catenoid(300.0, 200.0, 12, 3)  # cylinder: every quad planar
    x, f = base.mesh.vertices, base.mesh.faces
    rv = crossing_rivets(x, f, face_diagonals(x, f), extract_strips(x, f))
    assert np.allclose(rv.centres, x[f].mean(axis=1), atol=1e-9)


def test_grip_counts_the_sheets_each_rivet_clamps():
    x, f = node()
    fab = fabricate(x, f)
    rv = fab.rivets
    assert np.all(rv.grip >= 2)
    lapped = {int(fc) for u in fab.unfolds for fc in u.faces[u.tab]}
    three = set(np.flatnonzero(rv.grip == 3).tolist())
    assert three == {r for r in range(len(rv)) if int(rv.face[r]) in lapped}
    assert fab.counts["rivets.three_sheet"] == len(three)
    assert fab.counts["holes"] == int(rv.grip.sum())


def test_lap_rivets_sit_off_the_crossing_rivet():
    assert np.allclose(lap_fractions(2), [0.25, 0.75])
    assert len(lap_fractions(0)) == 0 and 0.5 not in lap_fractions(4)
    with pytest.raises(Exception, match="even"):
        lap_fractions(3)


def test_too_big_a_rivet_is_a_clear_error_naming_it():
    x, f = node()
    with pytest.raises(ClearanceError, match=r"rivet \d+ \(B-\d+ x W-\d+\).*edge_clearance") as err:
        fabricate(x, f, FabParams(rivet_diameter=80.0))
    assert "\n" not in str(err.value)


def test_edge_clearance_is_checked_on_the_cut_outline():
    x, f = node()
    fab = fabricate(x, f)
    from occa_build.fabrication.rivets import edge_margins

    worst = min(edge_margins(p.outline, p.holes, p.hole_diameter).min() for p in fab.parts)
    assert worst >= 3.0
    with pytest.raises(ClearanceError, match=r"rivet \d+ \(B-\d+ x W-\d+\)"):
        fabricate(x, f, FabParams(edge_clearance=worst + 1.0, rivet_diameter=4.1))
