"""Capture from the command line and as a cached build task, against the photos' ground truth."""

from __future__ import annotations

import json
import shutil
import sys
import tomllib
from pathlib import Path

import pytest

from conftest import ROOT, run_cli

sys.path.insert(0, str(ROOT / "tests" / "capture"))
from test_input_safety import huge_png  # noqa: E402

PROJECT = ROOT / "projects" / "catenoid-from-photo.toml"
TRUTH = json.loads((ROOT / "photos" / "catenoid_film_glare.json").read_text())


@pytest.fixture
def rig(tmp_path: Path) -> Path:
    """The sample project and its photos in a fresh folder."""
    shutil.copytree(ROOT / "photos", tmp_path / "photos")
    shutil.copy(PROJECT, tmp_path / "rig.toml")
    return tmp_path / "rig.toml"


def test_project_builds_from_photos_and_matches_the_truth(rig):
    res = run_cli("build", str(rig), cwd=rig.parent)
    assert res.returncode == 0, res.stderr
    out = rig.parent / "build" / "catenoid-from-photo"
    report = json.loads((out / "report.json").read_text())
    truth_r = [r["radius"] for r in TRUTH["rings"]]
    for ring, r in zip(report["capture"]["rings"], truth_r):
        assert abs(ring["radius"] - r) / r < 0.005
    assert abs(report["capture"]["separations"][0]["distance"] - TRUTH["separations"][0]) < 0.5
    film = report["film_check"]
    assert film["quality"] in ("good", "fair")
    assert abs(film["measured_neck_mm"] - TRUTH["film_neck_radius"]) / TRUTH["film_neck_radius"] < 0.02
    assert abs(film["relaxed_neck_mm"] - film["catenoid_neck_mm"]) / film["catenoid_neck_mm"] < 0.01
    assert len(list((out / "capture").glob("*-overlay.png"))) == 3
    # the photos' bytes are in the key: touching one re-runs capture
    photo = rig.parent / "photos" / "catenoid_dry_view2.jpg"
    photo.write_bytes(photo.read_bytes() + b"\0")
    lines = run_cli("explain", str(rig), cwd=rig.parent).stdout.splitlines()
    assert lines[0] == "capture: will run: input file photos/catenoid_dry_view2.jpg changed"


def test_capture_command_writes_rings_toml(rig):
    photos = [str(rig.parent / "photos" / f"catenoid_dry_view{i}.jpg") for i in (1, 2)]
    res = run_cli("capture", *photos, "--project", str(rig), "--out", "rings.toml", cwd=rig.parent)
    assert res.returncode == 0, res.stderr
    rings = tomllib.loads((rig.parent / "rings.toml").read_text())["topology"]["rings"]
    assert len(rings) == 2
    assert all(abs(r["radius"] - 60.0) < 0.3 for r in rings)
    assert abs(abs(rings[1]["centre"][2] - rings[0]["centre"][2]) - 60.0) < 0.5
    assert len(list(rig.parent.glob("rings-*-overlay.png"))) == 2


def test_capture_board_prints_pdf_and_png(tmp_path):
    for name in ("board.pdf", "board.png"):
        res = run_cli("capture", "board", "--out", name, cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    assert (tmp_path / "board.pdf").read_bytes().startswith(b"%PDF")
    assert (tmp_path / "board.png").read_bytes().startswith(b"\x89PNG")
    assert run_cli("capture", "board", "--out", "board.gif", cwd=tmp_path).returncode == 2


def _one_line_error(res, *words):
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_bad_photos_give_one_line_and_exit_2(rig):
    import cv2
    import numpy as np

    d = rig.parent
    cv2.imwrite(str(d / "blank.png"), np.full((600, 800, 3), 200, np.uint8))
    (d / "trunc.jpg").write_bytes((d / "photos" / "catenoid_dry_view1.jpg").read_bytes()[:3000])
    (d / "huge.png").write_bytes(huge_png())
    (d / "notes.jpg").write_text("not an image")
    for name, word in (("blank.png", "board"), ("trunc.jpg", "trunc.jpg"), ("huge.png", "huge.png"),
                       ("notes.jpg", "notes.jpg"), ("missing.jpg", "missing.jpg")):
        res = run_cli("capture", name, "--project", str(rig), cwd=d)
        _one_line_error(res, word)
    wrong = d / "wrong.toml"
    wrong.write_text(rig.read_text().replace("squares_x = 7", "squares_x = 9"))
    res = run_cli("capture", "photos/catenoid_dry_view1.jpg", "--project", str(wrong), cwd=d)
    _one_line_error(res)
    no_rings = d / "norings.toml"
    no_rings.write_text("[project]\nname = 'x'\n")
    _one_line_error(run_cli("capture", "photos/catenoid_dry_view1.jpg", "--project", str(no_rings), cwd=d),
                    "capture.rings")


def test_calibrate_command_recovers_the_focal_length(tmp_path):
    from occa_build.capture.synth import encode, render, scene_for

    names = []
    for i, seed in enumerate((11, 12, 13, 14)):
        img, gt = render(scene_for("clean", seed))
        (tmp_path / f"cal{i}.png").write_bytes(encode(img))
        names.append(f"cal{i}.png")
    res = run_cli("capture", "calibrate", *names, "--out", "cam.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    cam = json.loads((tmp_path / "cam.json").read_text())
    assert abs(cam["K"][0][0] - gt["K"][0][0]) / gt["K"][0][0] < 0.005
    _one_line_error(run_cli("capture", "calibrate", "missing.png", cwd=tmp_path), "missing.png")
