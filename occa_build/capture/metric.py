"""Millimetre geometry from image points: back-projection onto planes, circle fits, circle pose from a conic."""

from __future__ import annotations

import numpy as np


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal in-plane axes for a unit normal (e1 near board x)."""
    n = normal / np.linalg.norm(normal)
    ref = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = ref - n * (ref @ n)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def rays(uv: np.ndarray, K: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Board-frame ray directions for undistorted pixels."""
    return np.column_stack([uv, np.ones(len(uv))]) @ np.linalg.inv(K).T @ R


def backproject(uv: np.ndarray, K: np.ndarray, R: np.ndarray, C: np.ndarray, p0: np.ndarray,
                n: np.ndarray) -> np.ndarray:
    """Intersections (N, 3) of pixel rays from camera centre C with the plane through p0 with normal n."""
    d = rays(uv, K, R)
    t = ((p0 - C) @ n) / (d @ n)
    return C + t[:, None] * d


def fit_circle_2d(q: np.ndarray, iters: int = 10) -> tuple[np.ndarray, float, float]:
    """Geometric circle fit (Kasa start, Gauss-Newton): centre, radius, RMS residual."""
    A = np.column_stack([2 * q, np.ones(len(q))])
    sol = np.linalg.lstsq(A, np.sum(q * q, axis=1), rcond=None)[0]
    c, r = sol[:2], np.sqrt(sol[2] + sol[:2] @ sol[:2])
    for _ in range(iters):
        dv = q - c
        dist = np.linalg.norm(dv, axis=1)
        J = np.column_stack([-dv / dist[:, None], -np.ones(len(q))])
        step = np.linalg.lstsq(J, -(dist - r), rcond=None)[0]
        c, r = c + step[:2], r + step[2]
        if np.abs(step).max() < 1e-10:
            break
    res = np.linalg.norm(q - c, axis=1) - r
    return c, float(r), float(np.sqrt(np.mean(res ** 2)))


def fit_circle_on_plane(X: np.ndarray, p0: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Circle fit to points lying on a plane: 3D centre, radius, RMS (mm)."""
    e1, e2 = plane_basis(n)
    q = np.column_stack([(X - p0) @ e1, (X - p0) @ e2])
    c, r, rms = fit_circle_2d(q)
    return p0 + c[0] * e1 + c[1] * e2, r, rms


def circle_pose_from_conic(Q: np.ndarray, K: np.ndarray, radius: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Both (centre, unit normal) camera-frame solutions for a circle of known radius imaged as conic Q."""
    A = K.T @ Q @ K
    A = (A + A.T) / 2
    w, V = np.linalg.eigh(A)
    if np.sum(w > 0) == 1:
        w, V = -w[::-1], V[:, ::-1]
    order = np.argsort(-w)
    (l1, l2, l3), V = w[order], V[:, order]
    out = []
    for sgn in (1.0, -1.0):
        n = np.sqrt(max(l1 - l2, 0)) * V[:, 0] + sgn * np.sqrt(max(l2 - l3, 0)) * V[:, 2]
        n /= np.linalg.norm(n)
        if n[2] < 0:
            n = -n
        e1, e2 = plane_basis(n)
        H = np.column_stack([e1, e2, n])
        Cp = H.T @ A @ H
        Cp = Cp / (Cp[0, 0] + Cp[1, 1]) * 2
        c2 = -np.linalg.solve(Cp[:2, :2], Cp[:2, 2])
        r1 = np.sqrt(max(c2 @ Cp[:2, :2] @ c2 - Cp[2, 2], 1e-18))
        d = radius / r1
        out.append((d * (c2[0] * e1 + c2[1] * e2 + n), n))
    return out


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Unsigned angle between two lines (directions up to sign), degrees."""
    c = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(c, 1.0))))
