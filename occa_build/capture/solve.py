"""Per-photo metric ring geometry: plane back-projection, coaxial heights, conic cross-checks, jackknife errors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibrate import Pose
from .errors import CaptureError
from .metric import angle_deg, backproject, circle_pose_from_conic, fit_circle_on_plane
from .rings import NominalRing, RingImage

UP = np.array([0.0, 0.0, 1.0])
JACKKNIFE_SECTORS = 16
MAX_TILT_DEG = 1.0
MAX_RMS_MM = 0.3
MIN_INLIERS = 0.7


@dataclass(frozen=True)
class RingFrame:
    """One ring measured in one photo (board frame, mm), with its cross-checks."""

    method: str
    centre: np.ndarray
    radius: float
    centre_sigma: np.ndarray
    radius_sigma: float
    rms_mm: float
    tilt_deg: float
    twin_deg: float
    conic_offset_mm: float
    prior_deviation: float
    ref_circle: tuple[float, float, float, float]
    ref_sigma: tuple[float, float, float]
    flags: tuple[str, ...]


def _is_up(n: np.ndarray) -> bool:
    return angle_deg(n, UP) < 1e-6


def plan(noms: list[NominalRing], n_photos: int) -> list[tuple[str, int]]:
    """How each ring's plane is found: ('plane', -1), ('coaxial', reference index) or ('multi-view', -1)."""
    out = []
    for i, nom in enumerate(noms):
        n = np.asarray(nom.normal, float)
        if nom.plane_known:
            out.append(("plane", -1))
            continue
        if not _is_up(n):
            raise CaptureError(f"ring {i + 1}: a tilted ring needs plane_known = true (only rings parallel to the board "
                               f"may have an unknown height)")
        refs = [j for j, r in enumerate(noms) if r.plane_known and _is_up(np.asarray(r.normal, float))
                and np.hypot(*np.subtract(r.centre[:2], nom.centre[:2])) < 0.25 * min(r.radius, nom.radius)]
        if refs:
            out.append(("coaxial", refs[0]))
        elif n_photos >= 2:
            out.append(("multi-view", -1))
        else:
            raise CaptureError(f"ring {i + 1}: its height cannot be measured from one photo; set plane_known for it or "
                               f"for a coaxial ring, or give photos from two or more positions")
    return out


def _ref_circle(uv: np.ndarray, K: np.ndarray, pose: Pose, nom: NominalRing) -> tuple[np.ndarray, float, float]:
    n = np.asarray(nom.normal, float)
    n = n / np.linalg.norm(n)
    p0 = np.asarray(nom.centre, float)
    return fit_circle_on_plane(backproject(uv, K, pose.R, pose.camera_centre, p0, n), p0, n)


def _estimate(pts: list[np.ndarray], noms: list[NominalRing], how: list[tuple[str, int]], K: np.ndarray,
              pose: Pose) -> np.ndarray:
    """Rows per ring: centre xyz, radius, rms, then the reference-plane circle (cx, cy, r)."""
    C = pose.camera_centre
    out = np.full((len(noms), 8), np.nan)
    for i, (nom, p) in enumerate(zip(noms, pts)):
        c1, r1, rms = _ref_circle(p, K, pose, nom)
        out[i, 4:8] = rms, c1[0], c1[1], r1
        if how[i][0] == "plane":
            out[i, :4] = *c1, r1
    for i, (kind, j) in enumerate(how):
        if kind != "coaxial":
            continue
        z1 = noms[i].centre[2]
        s1 = z1 - C[2]
        d1 = out[i, 5:7] - C[:2]
        s = s1 * (d1 @ (out[j, :2] - C[:2])) / (d1 @ d1)
        out[i, :4] = *(C[:2] + s / s1 * d1), C[2] + s, s / s1 * out[i, 7]
    return out


def _jackknife(pts: list[np.ndarray], sectors: list[np.ndarray], fn) -> tuple[np.ndarray, np.ndarray]:
    """Full estimate and delete-one-sector jackknife standard errors."""
    full = fn(pts)
    reps = np.stack([fn([p[s != k] for p, s in zip(pts, sectors)]) for k in range(JACKKNIFE_SECTORS)])
    g = JACKKNIFE_SECTORS
    return full, np.sqrt((g - 1) / g * np.sum((reps - reps.mean(axis=0)) ** 2, axis=0))


def solve_frame(found: list[RingImage], noms: list[NominalRing], how: list[tuple[str, int]], K: np.ndarray,
                pose: Pose) -> tuple[list[RingFrame], np.ndarray]:
    """Ring geometry in one photo, and the estimate table with its jackknife errors for separations."""
    pts = [f.points for f in found]
    sectors = [np.minimum(((np.arctan2(p[:, 1] - f.ellipse.cy, p[:, 0] - f.ellipse.cx) + np.pi) / (2 * np.pi)
                           * JACKKNIFE_SECTORS).astype(int), JACKKNIFE_SECTORS - 1) for p, f in zip(pts, found)]
    fn = lambda ps: _estimate(ps, noms, how, K, pose)  # noqa: E731
    est, sig = _jackknife(pts, sectors, fn)
    frames = []
    for i, (nom, f) in enumerate(zip(noms, found)):
        centre, radius = est[i, :3], est[i, 3]
        flags: list[str] = []
        tilt = twin = offset = np.nan
        n_nom = np.asarray(nom.normal, float) / np.linalg.norm(nom.normal)
        if np.isfinite(radius):
            sols = circle_pose_from_conic(f.ellipse.conic(), K, radius)
            n_exp = pose.R @ n_nom
            sols.sort(key=lambda s: angle_deg(s[1], n_exp))
            tilt, twin = angle_deg(sols[0][1], n_exp), angle_deg(sols[1][1], n_exp)
            offset = float(np.linalg.norm(pose.R.T @ (sols[0][0] - pose.t) - centre))
            if tilt > MAX_TILT_DEG:
                flags.append(f"plane tilted {tilt:.2f} deg from the assumed normal")
            if offset > max(3.0, 0.05 * radius):
                flags.append(f"conic pose centre {offset:.2f} mm from the wire-point fit")
            if twin < 3 * max(tilt, 0.5):
                flags.append(f"two-fold pose ambiguity unresolved (twin {twin:.1f} deg); take a more oblique photo")
        prior = radius / nom.radius - 1 if np.isfinite(radius) else np.nan
        if abs(prior) > nom.radius_tol:
            flags.append(f"radius {radius:.2f} mm is {prior:+.1%} from the nominal {nom.radius:g} mm")
        if est[i, 4] > MAX_RMS_MM:
            flags.append(f"wire not circular: RMS {est[i, 4]:.2f} mm")
        if f.inlier_fraction < MIN_INLIERS:
            flags.append(f"only {f.inlier_fraction:.0%} of the wire edges agree")
        frames.append(RingFrame(how[i][0], centre, float(radius), sig[i, :3], float(sig[i, 3]), float(est[i, 4]),
                                float(tilt), float(twin), float(offset), float(prior), (*est[i, 5:8], nom.centre[2]),
                                tuple(sig[i, 5:8]), tuple(flags)))
    return frames, _separations_jk(pts, sectors, fn, len(noms))


def _separations_jk(pts, sectors, fn, n: int) -> np.ndarray:
    """Consecutive centre distances (n-1, 2): value and jackknife standard error."""
    def seps(ps):
        e = fn(ps)
        return np.linalg.norm(e[1:, :3] - e[:-1, :3], axis=1)
    if n < 2:
        return np.zeros((0, 2))
    val, sig = _jackknife(pts, sectors, seps)
    return np.column_stack([val, sig])
