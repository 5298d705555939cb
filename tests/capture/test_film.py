"""Film neck radius: the waisted-profile model checked against closed-form facts, and the silhouette measurement
checked against the renderer's ground truth: within 2 % where measured, refused with a reason otherwise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from occa_build.capture import BoardSpec, capture
from occa_build.capture.catenoid import neck_radius
from occa_build.capture.film import _Model
from occa_build.capture.synth import CONDITIONS, encode, render, scene_for

from capture_photos import nominal, photo, true_calibration

TOL = 0.02


class _Ring:
    def __init__(self, centre, radius):
        self.centre, self.radius = np.asarray(centre, float), float(radius)


def test_catenoid_neck_satisfies_boundary_and_goldschmidt_limit() -> None:
    c = neck_radius(60.0, 60.0)
    assert abs(c * np.cosh(30.0 / c) - 60.0) < 1e-9 and 0.5 * 60 < c < 60
    assert neck_radius(100.0, 132.0) is not None and neck_radius(100.0, 133.0) is None


def test_profile_family_passes_through_rings_and_contains_the_catenoid() -> None:
    m = _Model(_Ring((10, 20, 5), 60.0), _Ring((10, 20, 65), 60.0))
    assert abs(m.expected - neck_radius(60.0, 60.0)) < 1e-7
    for a in (35.0, m.expected, 58.0):
        r, _ = m.radius(a, np.array([0.0, m.h]))
        assert np.allclose(r, 60.0) and abs(m.radius(a, np.linspace(0, m.h, 2001))[0].min() - a) < 1e-3
    c, _ = m.params(m.expected)
    assert abs(c - m.expected) < 1e-6                                  # the catenoid is the member with c = a
    u = _Model(_Ring((0, 0, 0), 55.0), _Ring((0, 0, 50), 65.0))          # unequal rings: r = c cosh((s - s0) / c)
    c, s0 = u.params(u.expected)
    assert abs(c - u.expected) < 1e-6 and np.allclose(c * np.cosh((np.array([0, 50]) - s0) / c), [55, 65])


def test_contour_generator_is_tangent_to_the_view_rays() -> None:
    m = _Model(_Ring((0, 0, 20), 60.0), _Ring((0, 0, 80), 60.0))
    C = np.array([150.0, -420.0, 360.0])
    s = np.linspace(3, 57, 30)
    a = 48.0
    P, ok = m.contour(a, s, C)
    assert ok.all()
    r, dr = m.radius(a, s)
    for side in P:
        radial = side - m.A - s[:, None] * m.w
        assert np.allclose(np.linalg.norm(radial, axis=1), r)
        N = radial / r[:, None] - dr[:, None] * m.w
        assert np.max(np.abs(np.sum((side - C) * N, axis=1)) / np.linalg.norm(side - C, axis=1)) < 1e-9


def _film(condition: str, seed: int, **scene):
    if scene:
        img, gt = render(replace(scene_for(condition, seed), **scene))
        data = encode(img)
    else:
        data, gt = photo(condition, seed)
    res = capture([(f"{condition}-{seed}.png", data)], BoardSpec(), nominal(gt), true_calibration(gt), check_film=True)
    return res, res.frames[0].film, gt


def _check(film, gt) -> float | None:
    """Relative error when measured, None when refused (then a reason must be given)."""
    if not film.measured:
        assert film.reason and film.quality == "refused" and film.to_dict()["neck_radius"] is None
        return None
    err = film.neck_radius / gt["film_neck_radius"] - 1
    assert abs(err) < TOL, (err, film)
    assert 0 < film.neck_sigma < 0.01 * film.neck_radius and film.quality in ("good", "fair")
    return err


@pytest.mark.parametrize("seed", [71, 72])
def test_film_neck_radius_measured_or_refused(seed: int) -> None:
    res, film, gt = _film("film", seed)
    err = _check(film, gt)
    if err is not None:
        assert res.film is film and abs(film.deviation - (film.neck_radius / film.expected_neck - 1)) < 1e-12


def test_film_result_reports_expected_value() -> None:
    res, film, gt = _film("film", 21)
    assert film is not None and abs(film.expected_neck / gt["film_neck_radius"] - 1) < 0.01
    assert set(film.to_dict()) >= {"neck_radius", "neck_sigma", "expected_neck", "deviation", "quality", "reason"}
    _check(film, gt)


@pytest.mark.parametrize("seed", [72])
def test_no_film_is_refused_not_measured(seed: int) -> None:
    res, film, gt = _film("mild", seed)
    assert gt["film_neck_radius"] is None
    assert film is not None and not film.measured and film.reason and res.film is None


@pytest.mark.slow
def test_film_neck_accuracy_over_random_views() -> None:
    errs, refused = [], []
    for seed in range(71, 91):
        _, film, gt = _film("film", seed)
        e = _check(film, gt)
        (refused if e is None else errs).append(seed if e is None else abs(e))
    assert len(errs) >= 10, refused
    assert np.median(errs) < 0.008 and max(errs) < TOL


@pytest.mark.slow
@pytest.mark.parametrize("seed", [71, 72])
def test_film_seen_from_above_is_refused_or_right(seed: int) -> None:
    _, film, gt = _film("film", seed, elevation_deg=(65.0, 80.0))
    _check(film, gt)


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.01, 0.003])
def test_faint_film_is_refused_or_right(alpha: float) -> None:
    _, film, gt = _film("film", 71, conditions=replace(CONDITIONS["film"], film_alpha=alpha))
    _check(film, gt)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [71, 72, 73, 74])
def test_harsh_photos_are_refused_or_right(seed: int) -> None:
    _, film, gt = _film("harsh", seed)
    _check(film, gt)
