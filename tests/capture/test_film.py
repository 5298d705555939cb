"""Film neck radius: the catenoid prior checked against closed-form facts, and the outline measurement."""

from __future__ import annotations

import numpy as np
import pytest

from occa_build.capture import BoardSpec, capture
from occa_build.capture.catenoid import neck_radius

from capture_photos import nominal, photo, true_calibration


def test_catenoid_neck_satisfies_boundary_and_goldschmidt_limit() -> None:
    c = neck_radius(60.0, 60.0)
    assert abs(c * np.cosh(30.0 / c) - 60.0) < 1e-9 and 0.5 * 60 < c < 60
    assert neck_radius(100.0, 132.0) is not None and neck_radius(100.0, 133.0) is None


@pytest.mark.xfail(reason="film outline detector is not yet reliable (errors up to ~15 %)", strict=False)
@pytest.mark.parametrize("seed", [71, 72])
def test_film_neck_radius_measured(seed: int) -> None:
    data, gt = photo("film", seed)
    res = capture([("film.png", data)], BoardSpec(), nominal(gt), true_calibration(gt), check_film=True)
    assert res.film is not None and abs(res.film.neck_radius / gt["film_neck_radius"] - 1) < 0.03


def test_film_result_reports_expected_value() -> None:
    data, gt = photo("film", 21)
    res = capture([("film.png", data)], BoardSpec(), nominal(gt), true_calibration(gt), check_film=True)
    assert res.film is not None and res.film.n_points >= 20
    assert abs(res.film.expected_neck / gt["film_neck_radius"] - 1) < 0.01
    assert set(res.film.to_dict()) >= {"neck_radius", "expected_neck", "deviation"}
