"""Model-guided ring detection in one photo: predict the ellipse, sample across the wire, fit robustly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occa_build.opencv import cv2
from . import ellipse, profiles
from .calibrate import Calibration, Pose
from .errors import CaptureError
from .metric import plane_basis

N_PROFILES = 720
MIN_COVERAGE = 0.35
COARSE_TOL_PX = 2.0
FINE_TOL_PX = 0.7


@dataclass(frozen=True)
class NominalRing:
    """Design intent for one ring (board frame, mm); the radius is a prior, not a measurement.

    ``plane_known``: the ring's plane (through ``centre`` with ``normal``) is exact, e.g. the ring rests on
    spacers of known height. Otherwise only the normal is assumed and the height is measured.
    """

    radius: float
    centre: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    plane_known: bool = False
    wire_mm: float = 1.6
    radius_tol: float = 0.06
    centre_tol_mm: float = 5.0


@dataclass(frozen=True)
class RingImage:
    """Wire centre-line points of one ring in one photo (undistorted px) and the fitted ellipse."""

    points: np.ndarray
    ellipse: ellipse.Ellipse
    predicted: ellipse.Ellipse
    coverage: float
    inlier_fraction: float
    raw_points: np.ndarray
    inliers: np.ndarray


class _Camera:
    """Maps between distorted image pixels and undistorted (ideal pinhole) pixels."""

    def __init__(self, calib: Calibration) -> None:
        self.K = np.asarray(calib.K, float)
        self.dist = np.asarray(calib.dist, float).ravel()
        self.distorted = bool(np.any(self.dist != 0))

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        if not self.distorted or len(uv) == 0:
            return uv
        return cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist, P=self.K).reshape(-1, 2)

    def distort(self, uv: np.ndarray) -> np.ndarray:
        if not self.distorted:
            return uv
        xn = np.column_stack([uv, np.ones(len(uv))]) @ np.linalg.inv(self.K).T
        return cv2.projectPoints(xn, np.zeros(3), np.zeros(3), self.K, self.dist)[0].reshape(-1, 2)

    def curve_with_normals(self, uv_und: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed undistorted curve -> distorted points and unit normals."""
        pts = self.distort(uv_und)
        tang = np.roll(pts, -1, axis=0) - np.roll(pts, 1, axis=0)
        nrm = np.column_stack([tang[:, 1], -tang[:, 0]])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
        return pts, nrm


def predict(nom: NominalRing, pose: Pose, K: np.ndarray, n: int = N_PROFILES) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted pixels of the nominal ring and the depth (mm) of each sample."""
    nrm = np.asarray(nom.normal, float)
    e1, e2 = plane_basis(nrm / np.linalg.norm(nrm))
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    X = np.asarray(nom.centre) + nom.radius * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
    Xc = X @ pose.R.T + pose.t
    uv = Xc @ K.T
    return uv[:, :2] / uv[:, 2:], Xc[:, 2]


def _angles(pts: np.ndarray, centre: np.ndarray) -> np.ndarray:
    return np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0])


def _centre_line(gray: np.ndarray, cam: _Camera, curve: np.ndarray, half: float, step: float, wire_px: float,
                 coarse: bool, others: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted wire points found on profiles across a closed curve, and which profiles succeeded.

    Samples nearer to another ring's ellipse (conics in ``others``) than to this curve are blanked; used on
    the coarse pass only, because blanking biases the sub-pixel edges (RANSAC rejects those profiles instead).
    """
    pts, nrm = cam.curve_with_normals(curve)
    prof, off = profiles.sample(gray, pts, nrm, half, step)
    if others:
        grid = cam.undistort((pts[:, None, :] + off[None, :, None] * nrm[:, None, :]).reshape(-1, 2))
        own = np.abs(off)[None, :].repeat(len(pts), 0).ravel()
        other = np.min([ellipse.residuals(Q, grid) for Q in others], axis=0)
        blank = (other < own).reshape(prof.shape) & (prof >= 0)
        prof = np.where(blank, np.max(prof, axis=1, keepdims=True), prof)
    if coarse:
        x, valid = profiles.darkest(prof, off, wire_px)
    else:
        x, _, valid = profiles.band_centre(prof, off, wire_px)
    return cam.undistort(pts + x[:, None] * nrm)[valid], valid


def _setup(gray: np.ndarray, nom: NominalRing, pose: Pose, cam: _Camera, name: str, label: str):
    """Predicted curve (undistorted, counter-clockwise), its ellipse, wire width and search half-length (px)."""
    h, w = gray.shape
    pred, depth = predict(nom, pose, cam.K)
    shown = cam.distort(pred)
    inside = np.mean((shown[:, 0] > 2) & (shown[:, 0] < w - 3) & (shown[:, 1] > 2) & (shown[:, 1] < h - 3))
    if inside < 0.9 or np.any(depth <= 0):
        c = shown.mean(axis=0)
        raise CaptureError(f"{name}: {label} is predicted outside the photo (around pixel ({c[0]:.0f}, {c[1]:.0f})); "
                           f"check its nominal centre")
    px_per_mm = cam.K[0, 0] / np.median(depth)
    wire_px = max(nom.wire_mm * px_per_mm, 1.5)
    half = float(np.clip(px_per_mm * (nom.radius * nom.radius_tol + nom.centre_tol_mm * 0.5) + wire_px, 8, 80))
    if _signed_area(pred) < 0:
        pred = pred[::-1]
    return pred, ellipse.fit(pred), wire_px, half


def find_rings(gray: np.ndarray, noms: list[NominalRing], pose: Pose, calib: Calibration, name: str,
               labels: list[str], seed: int = 0) -> list[RingImage]:
    """Locate every ring's wire in a grey image (float32), guided by nominal geometry and the board pose.

    Coarse pass on long profiles across the predicted ellipses, then two fine passes across the fitted ones;
    each ring ignores image samples that lie nearer to another ring's current ellipse.
    """
    cam = _Camera(calib)
    setups = [_setup(gray, nom, pose, cam, name, lab) for nom, lab in zip(noms, labels)]
    rng = np.random.default_rng(seed)
    where = [f"near pixel ({p.cx:.0f}, {p.cy:.0f})" for _, p, _, _ in setups]
    current = [p for _, p, _, _ in setups]
    pts_all = []
    for i, (pred, pred_e, wire_px, half) in enumerate(setups):
        others = [e.conic() for j, e in enumerate(current) if j != i]
        pts, valid = _centre_line(gray, cam, pred, half, 0.5, wire_px, True, others)
        if valid.mean() < MIN_COVERAGE:
            raise CaptureError(f"{name}: {labels[i]} not found {where[i]} (wire seen on {valid.mean():.0%} of the "
                               f"predicted ellipse)")
        pts_all.append(pts)
    coarse = []
    for i, pts in enumerate(pts_all):
        try:
            e, _ = ellipse.ransac(pts, _angles(pts, (current[i].cx, current[i].cy)),
                                  COARSE_TOL_PX + 0.15 * setups[i][2], rng)
        except ValueError:
            raise CaptureError(f"{name}: {labels[i]} not found {where[i]} (no consistent ellipse in the wire "
                               f"edges)") from None
        coarse.append(e)
    current = coarse
    out = []
    for i, (_, pred_e, wire_px, _) in enumerate(setups):
        e = current[i]
        try:
            for half_fine in (wire_px + 6, wire_px / 2 + 5):
                curve, _ = e.points(N_PROFILES)
                pts, valid = _centre_line(gray, cam, curve, half_fine, 0.25, wire_px, False, [])
                e, inl = ellipse.ransac(pts, _angles(pts, (e.cx, e.cy)), FINE_TOL_PX, rng)
        except ValueError:
            raise CaptureError(f"{name}: {labels[i]} not found {where[i]} (no consistent ellipse in the wire "
                               f"edges)") from None
        coverage = float(valid.mean() * inl.mean())
        if coverage < MIN_COVERAGE:
            raise CaptureError(f"{name}: {labels[i]} not found {where[i]} (only {coverage:.0%} of the wire fits an "
                               f"ellipse)")
        out.append(RingImage(pts[inl], e, pred_e, coverage, float(inl.mean()), pts, inl))
    return out


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) / 2)
