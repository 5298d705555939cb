"""Several photos: combination, multi-view heights, calibration from the measurement photos, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from occa_build.capture import BoardSpec, NominalRing, capture, rings_toml

from capture_photos import nominal, photo, true_calibration


def test_two_photos_combine_and_are_deterministic() -> None:
    shots = [photo("clean", 31), photo("clean", 32)]
    gt = shots[0][1]
    args = ([(f"p{i}.png", d) for i, (d, _) in enumerate(shots)], BoardSpec(), nominal(gt), true_calibration(gt))
    a, b = capture(*args), capture(*args)
    assert a.to_dict() == b.to_dict() and rings_toml(a) == rings_toml(b)
    assert [f.overlay_png for f in a.frames] == [f.overlay_png for f in b.frames]
    assert all(r.photos_used == 2 for r in a.rings)
    assert abs(a.separations[0].distance - gt["separations"][0]) < 0.1


def test_unknown_heights_from_two_positions() -> None:
    shots = [photo("clean", 41), photo("clean", 42), photo("clean", 43)]
    gt = shots[0][1]
    noms = [NominalRing(t["radius"] * 1.03, tuple(np.add(t["centre"], (2.0, -2.0, 5.0)))) for t in gt["rings"]]
    res = capture([(f"p{i}.png", d) for i, (d, _) in enumerate(shots)], BoardSpec(), noms, true_calibration(gt))
    assert [r.method for r in res.rings] == ["multi-view", "multi-view"]
    for r, t in zip(res.rings, gt["rings"]):
        assert abs(r.radius / t["radius"] - 1) < 0.005
        assert abs(r.centre[2] - t["centre"][2]) < 1.0
    assert abs(res.separations[0].distance - gt["separations"][0]) < 0.5


def test_focal_length_from_the_board_when_uncalibrated() -> None:
    shots = [photo("clean", 51), photo("clean", 52)]
    gt = shots[0][1]
    res = capture([(f"p{i}.png", d) for i, (d, _) in enumerate(shots)], BoardSpec(), nominal(gt), None)
    assert res.calibration.source == "focal-from-board"
    assert abs(res.calibration.K[0, 0] / gt["K"][0][0] - 1) < 0.005
    assert all(abs(r.radius / t["radius"] - 1) < 0.005 for r, t in zip(res.rings, gt["rings"]))


def test_rings_toml_fragment() -> None:
    data, gt = photo("clean", 11)
    text = rings_toml(capture([("a.png", data)], BoardSpec(), nominal(gt), true_calibration(gt)))
    import tomllib
    rings = tomllib.loads(text)["topology"]["rings"]
    assert len(rings) == 2
    for r, t in zip(rings, gt["rings"]):
        assert abs(r["radius"] - t["radius"]) < 0.05 and len(r["centre"]) == 3 and r["normal"] == [0.0, 0.0, 1.0]
    rig = tomllib.loads(rings_toml(capture([("a.png", data)], BoardSpec(), nominal(gt), true_calibration(gt)), "rig"))
    zs = [r["centre"][2] for r in rig["topology"]["rings"]]
    assert abs(zs[0] + zs[1]) < 0.02 and abs(zs[1] - zs[0] - gt["separations"][0]) < 0.1


@pytest.mark.slow
def test_lens_distortion_with_calibration() -> None:
    from dataclasses import replace

    from occa_build.capture.synth import CONDITIONS, encode, render, scene_for
    sc = scene_for("mild", 61)
    img, gt = render(replace(sc, conditions=replace(CONDITIONS["mild"], k1=-0.12)))
    res = capture([("d.png", encode(img))], BoardSpec(), nominal(gt), true_calibration(gt))
    assert all(abs(r.radius / t["radius"] - 1) < 0.002 for r, t in zip(res.rings, gt["rings"]))
