"""Combine per-photo ring measurements: weighted means, multi-view heights, separations."""

from __future__ import annotations

import numpy as np

from .calibrate import Pose
from .errors import CaptureError
from .solve import RingFrame


def weighted(values: np.ndarray, sigmas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse-variance mean over axis 0; error is the larger of the propagated and the scatter-based one."""
    v, s = np.atleast_2d(values.T).T, np.atleast_2d(sigmas.T).T
    w = 1.0 / np.maximum(s, 1e-6) ** 2
    mean = np.sum(w * v, axis=0) / np.sum(w, axis=0)
    err = np.sqrt(1.0 / np.sum(w, axis=0))
    if len(v) > 1:
        err = np.maximum(err, np.std(v, axis=0, ddof=1) / np.sqrt(len(v)))
    return mean, err


def multi_view(frames: list[RingFrame], poses: list[Pose], label: str) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Centre, radius and their errors of a ring parallel to the board from photos taken at different positions.

    Per photo the wire points back-projected onto a reference plane z1 give a circle (c1, r1); the true circle
    at height z is its homothety about the camera foot point, which is linear in (cx, cy, z, r).
    """
    rows, rhs, wts = [], [], []
    for f, p in zip(frames, poses):
        cx1, cy1, r1, z1 = f.ref_circle
        C = p.camera_centre
        a = (np.array([cx1, cy1]) - C[:2]) / (z1 - C[2])
        b = r1 / (C[2] - z1)
        rows += [[1, 0, -a[0], 0], [0, 1, -a[1], 0], [0, 0, b, 1]]
        rhs += [C[0] - C[2] * a[0], C[1] - C[2] * a[1], b * C[2]]
        sx, sy, sr = (max(s, 1e-4) for s in f.ref_sigma)
        wts += [1 / sx, 1 / sy, 1 / sr]
    A, y, w = np.array(rows, float), np.array(rhs), np.array(wts)
    Aw = A * w[:, None]
    if len(frames) < 2 or np.linalg.cond(Aw) > 1e8:
        raise CaptureError(f"{label}: height not observable; photograph from at least two clearly different positions")
    sol, *_ = np.linalg.lstsq(Aw, y * w, rcond=None)
    res = (A @ sol - y) * w
    dof = max(len(y) - 4, 1)
    cov = np.linalg.inv(Aw.T @ Aw) * max(1.0, float(res @ res) / dof)
    sig = np.sqrt(np.diag(cov))
    return sol[:3], float(sol[3]), sig[:3], float(sig[3])
