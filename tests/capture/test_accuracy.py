"""Accuracy against the renderer's ground truth on fresh random views."""

from __future__ import annotations

import numpy as np
import pytest

from occa_build.capture import BoardSpec, capture

from capture_photos import nominal, photo, true_calibration


def errors(condition: str, seed: int) -> tuple[list[float], float, object]:
    data, gt = photo(condition, seed)
    res = capture([(f"{condition}-{seed}.png", data)], BoardSpec(), nominal(gt), true_calibration(gt))
    rad = [abs(r.radius / t["radius"] - 1) for r, t in zip(res.rings, gt["rings"])]
    sep = abs(res.separations[0].distance - gt["separations"][0])
    return rad, sep, res


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_clean_photo_accuracy(seed: int) -> None:
    rad, sep, res = errors("clean", seed)
    assert res.ok and res.frames[0].accepted, res.frames[0].flags
    assert max(rad) < 0.0005
    assert sep < 0.1


@pytest.mark.parametrize("seed", [21, 22])
def test_film_glare_noise_accuracy(seed: int) -> None:
    rad, sep, res = errors("film", seed)
    assert res.ok, res.frames[0].flags
    assert max(rad) < 0.005
    assert sep < 0.5


def test_centres_and_normals_match_truth() -> None:
    _, gt = photo("clean", 11)
    _, _, res = errors("clean", 11)
    for r, t in zip(res.rings, gt["rings"]):
        assert np.linalg.norm(np.subtract(r.centre, t["centre"])) < 0.2
        assert np.allclose(r.normal, t["normal"])
        assert 0 < r.radius_sigma < 0.2


def test_uncertainty_is_reported_for_separation() -> None:
    _, sep, res = errors("clean", 12)
    s = res.separations[0]
    assert s.rings == (1, 2) and 0 < s.sigma < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("condition,rad_tol,sep_tol", [("clean", 0.0005, 0.1), ("mild", 0.0005, 0.1),
                                                       ("film", 0.005, 0.5)])
def test_many_views(condition: str, rad_tol: float, sep_tol: float) -> None:
    results = [errors(condition, 100 + s) for s in range(8)]
    assert all(r[2].ok for r in results)
    assert max(max(r[0]) for r in results) < rad_tol
    assert max(r[1] for r in results) < sep_tol


@pytest.mark.slow
def test_harsh_is_accurate_or_flagged() -> None:
    for s in range(6):
        rad, sep, res = errors("harsh", 200 + s)
        assert (max(rad) < 0.005 and sep < 0.5) or not res.frames[0].accepted
