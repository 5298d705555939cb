"""Overlay image showing what the capture stage detected in a photo."""

from __future__ import annotations

import numpy as np

from occa_build.opencv import cv2
from .calibrate import Calibration, Pose
from .rings import RingImage

MAX_SIDE = 1280


def _poly(img: np.ndarray, pts: np.ndarray, colour: tuple[int, int, int], scale: float, width: int = 1) -> None:
    cv2.polylines(img, [np.round(pts * scale * 16).astype(np.int32).reshape(-1, 1, 2)], True, colour, width,
                  cv2.LINE_AA, 4)


def overlay_png(image: np.ndarray, pose: Pose, calib: Calibration, board_px: np.ndarray,
                found: list[RingImage], labels: list[str], distort) -> bytes:
    """PNG (longest side <= 1280 px): board corners and axes, predicted and fitted ellipses, wire points."""
    scale = min(1.0, MAX_SIDE / max(image.shape[:2]))
    img = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else image.copy()
    for u, v in np.round(board_px * scale).astype(int):
        cv2.circle(img, (int(u), int(v)), 3, (255, 0, 255), 1, cv2.LINE_AA)
    K = np.asarray(calib.K, float).copy()
    K[:2] *= scale
    cv2.drawFrameAxes(img, K, np.asarray(calib.dist, float), pose.rvec, pose.t, 40.0, 2)
    for f, label in zip(found, labels):
        _poly(img, distort(f.predicted.points(180)[0]), (255, 160, 0), scale)
        _poly(img, distort(f.ellipse.points(360)[0]), (0, 230, 255), scale)
        pts = distort(f.raw_points) * scale
        for (u, v), ok in zip(np.round(pts).astype(int), f.inliers):
            img[np.clip(v, 0, img.shape[0] - 1), np.clip(u, 0, img.shape[1] - 1)] = (0, 220, 0) if ok else (0, 0, 255)
        top = distort(f.ellipse.points(4)[0])[3] * scale
        cv2.putText(img, label, (int(top[0]) + 6, int(top[1]) - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3,
                    cv2.LINE_AA)
        cv2.putText(img, label, (int(top[0]) + 6, int(top[1]) - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 3])[1].tobytes()
