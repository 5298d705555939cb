"""Junction topologies relax to minimal surfaces; over-long pipes pinch with a clear error."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from occa_build.geometry.laplacian import mesh_area
from occa_build.geometry.relax import SurfaceCollapseError, relax_minimal
from occa_build.geometry.subdivision import catmull_clark
from occa_build.geometry.topologies import four_leg_node, pipe_star, six_leg_node

TOL = 1e-6  # max |H| * sqrt(area) at free vertices


def inside_boundary_hull(x: np.ndarray, boundary: np.ndarray) -> bool:
    """Convex-hull property of minimal surfaces: every point lies in the hull of the boundary."""
    hull = ConvexHull(boundary)
    scale = np.ptp(boundary, axis=0).max()
    return bool((hull.equations[:, :3] @ x.T + hull.equations[:, 3:4] <= 1e-6 * scale).all())


@pytest.mark.parametrize(
    "make",
    [
        lambda: catmull_clark(catmull_clark(four_leg_node())),
        lambda: catmull_clark(catmull_clark(six_leg_node())),
        lambda: catmull_clark(pipe_star()),
    ],
    ids=["four_leg_node", "six_leg_node", "pipe_star"],
)
def test_junctions_relax_to_minimal_surfaces(make):
    m = make().mesh
    x, info = relax_minimal(m, tol=TOL)
    assert info.converged and info.max_curvature < TOL
    assert np.array_equal(x[m.fixed], m.vertices[m.fixed])
    assert info.area < mesh_area(m.vertices, m.faces)
    assert inside_boundary_hull(x, m.vertices[m.fixed])


@pytest.mark.parametrize("ratio", [1.5, 3.0])
def test_pipe_legs_too_long_for_their_radius_pinch(ratio):
    with pytest.raises(SurfaceCollapseError, match="pinched") as err:
        relax_minimal(catmull_clark(pipe_star(length=ratio * 500.0, radius=500.0)).mesh)
    assert "enlarge the pipe radius" in str(err.value)
