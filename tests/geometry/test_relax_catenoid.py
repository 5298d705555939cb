"""Relaxation against the analytic catenoid (independent root finding, not our output)."""

import numpy as np
import pytest
from scipy.optimize import brentq

from occa_build.geometry.relax import SurfaceCollapseError, relax_minimal, relax_springs
from occa_build.geometry.topologies import catenoid


def analytic(radius: float, separation: float) -> tuple[float, float]:
    """Stable catenoid neck a (R = a cosh(h / 2a), large root) and area pi a (h + a sinh(h / a))."""
    h = separation
    t0 = brentq(lambda t: t * np.tanh(t) - 1.0, 0.5, 2.0)  # turning point of a cosh(h/2a)
    a = brentq(lambda a: a * np.cosh(h / (2 * a)) - radius, h / (2 * t0), radius)
    return a, np.pi * a * (h + a * np.sinh(h / a))


def neck_and_area(h: float, around: int, along: int):
    x, info = relax_minimal(catenoid(1.0, h, around, along).mesh)
    r = np.hypot(x[:, 0], x[:, 1])
    return r[np.abs(x[:, 2]) < 1e-9].mean(), info


def test_reference_values():
    a, area = analytic(1.0, 1.0)
    assert a == pytest.approx(0.848338, abs=1e-6)
    assert area == pytest.approx(5.991797, abs=1e-6)


def test_catenoid_h1_default_resolution_within_0p1_percent():
    a, area = analytic(1.0, 1.0)
    neck, info = neck_and_area(1.0, 64, 32)
    assert info.converged and info.max_curvature < 1e-6
    assert abs(neck - a) / a < 1e-3
    assert abs(info.area - area) / area < 1e-3


def test_catenoid_error_falls_by_3x_per_refinement():
    a, _ = analytic(1.0, 1.0)
    errs = [abs(neck_and_area(1.0, n, n // 2)[0] - a) for n in (32, 64, 128)]
    assert errs[0] / errs[1] >= 3.0
    assert errs[1] / errs[2] >= 3.0


def test_catenoid_h1p2_within_0p1_percent():
    a, area = analytic(1.0, 1.2)
    neck, info = neck_and_area(1.2, 96, 48)
    assert info.converged
    assert abs(neck - a) / a < 1e-3
    assert abs(info.area - area) / area < 1e-3


@pytest.mark.parametrize("h", [1.4, 2.0])
def test_rings_too_far_apart_raise_collapse(h):
    with pytest.raises(SurfaceCollapseError, match="pinched") as err:
        relax_minimal(catenoid(1.0, h, 32, 16).mesh)
    assert "1.3255" in str(err.value)
    assert isinstance(err.value, ValueError)


def test_relaxed_vertices_stay_on_the_surface_of_revolution():
    a, _ = analytic(1.0, 1.0)
    x, _ = relax_minimal(catenoid(1.0, 1.0, 64, 32).mesh)
    r = np.hypot(x[:, 0], x[:, 1])
    assert np.max(np.abs(r - a * np.cosh(x[:, 2] / a))) < 2e-3


def test_springs_are_not_minimal_on_a_non_conformal_grid():
    # zero-length springs: closed form r_j = R cosh(l (j - m/2)) / cosh(l m / 2), cosh l = 2 - cos(2 pi / n)
    n, m = 32, 16
    x, info = relax_springs(catenoid(1.0, 1.0, n, m).mesh)
    lam = np.arccosh(2 - np.cos(2 * np.pi / n))
    r = np.hypot(x[:, 0], x[:, 1])
    assert r[np.abs(x[:, 2]) < 1e-9].mean() == pytest.approx(1 / np.cosh(lam * m / 2), rel=1e-9)
    assert info.max_curvature > 1e-2


def test_relaxation_is_deterministic():
    m = catenoid(1.0, 1.0, 24, 12).mesh
    assert relax_minimal(m)[0].tobytes() == relax_minimal(m)[0].tobytes()
