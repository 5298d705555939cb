"""Board files: deterministic, detectable, true scale; calibration from several board views."""

from __future__ import annotations

import struct
from dataclasses import replace

import cv2
import numpy as np

from occa_build.capture import BoardSpec, calibrate, load_calibration, make_board
from occa_build.capture.board import board_pdf, board_png
from occa_build.capture.synth import Scene, render


def test_png_is_deterministic_detectable_and_true_scale() -> None:
    spec = BoardSpec()
    a, b = board_png(spec, 200), board_png(spec, 200)
    assert a == b
    i = a.index(b"pHYs")
    ppm = struct.unpack(">I", a[i + 4:i + 8])[0]
    assert abs(ppm - 200 / 0.0254) < 200 / 0.0254 * 0.005
    img = cv2.imdecode(np.frombuffer(a, np.uint8), cv2.IMREAD_GRAYSCALE)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(make_board(spec)).detectBoard(img)
    assert len(ids) == (spec.squares_x - 1) * (spec.squares_y - 1)
    pts = np.asarray(corners).reshape(-1, 2)[np.argsort(np.ravel(ids))].reshape(spec.squares_y - 1, spec.squares_x - 1, 2)
    pitch_mm = np.linalg.norm(np.diff(pts, axis=1), axis=2).mean() / (ppm / 1000)
    assert abs(pitch_mm - spec.square_mm) < 0.05


def test_pdf_is_deterministic_and_sized_in_points() -> None:
    spec = BoardSpec()
    a = board_pdf(spec)
    assert a == board_pdf(spec) and a.startswith(b"%PDF-1.4") and a.rstrip().endswith(b"%%EOF")
    box = [float(v) for v in a.split(b"/MediaBox [")[1].split(b"]")[0].split()]
    assert [round(v / 72 * 25.4) for v in box[2:]] in ([210, 297], [297, 210], [297, 420], [420, 297])
    w_px = int(a.split(b"/Width ")[1].split()[0])
    w_pt = float(a.split(b"stream\nq ")[1].split()[0])
    sq_px = round(spec.square_mm * 300 / 25.4)
    assert abs(w_pt / w_px * sq_px / 72 * 25.4 - spec.square_mm) < 1e-3


def test_calibrate_recovers_focal_length() -> None:
    views, truth = [], None
    for seed in range(4):
        img, gt = render(replace(Scene(), rings=(), seed=seed, elevation_deg=(30, 70), azimuth_deg=(-40, 40),
                                 roll_deg=(-30, 30), distance_mm=(380, 520)))
        views.append((f"v{seed}.png", img))
        truth = gt
    cal = calibrate(views, BoardSpec())
    assert cal.source == "calibrated" and cal.rms < 0.5
    assert abs(cal.K[0, 0] / truth["K"][0][0] - 1) < 0.01
    again = load_calibration(cal.to_json())
    assert np.allclose(again.K, cal.K) and again.image_size == cal.image_size
