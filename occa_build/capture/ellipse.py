"""Ellipses as conics: conversion, geometric residuals, sampling, and stratified RANSAC with fitEllipseDirect."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occa_build.opencv import cv2


@dataclass(frozen=True)
class Ellipse:
    """Centre (px), semi-axes a >= b (px), angle of the a-axis (rad)."""

    cx: float
    cy: float
    a: float
    b: float
    angle: float

    @classmethod
    def from_box(cls, box: tuple) -> "Ellipse":
        """From an OpenCV RotatedRect ((cx, cy), (w, h), angle_deg) of full axis lengths."""
        (cx, cy), (w, h), ang = box
        th = np.radians(ang)
        if w >= h:
            return cls(float(cx), float(cy), w / 2, h / 2, float(th))
        return cls(float(cx), float(cy), h / 2, w / 2, float(th + np.pi / 2))

    def conic(self) -> np.ndarray:
        """Symmetric 3x3 Q with x^T Q x = 0 on the ellipse (homogeneous pixels), negative inside."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        T = np.array([[c, s, -(c * self.cx + s * self.cy)], [-s, c, s * self.cx - c * self.cy], [0, 0, 1.0]])
        return T.T @ np.diag([1 / self.a ** 2, 1 / self.b ** 2, -1.0]) @ T

    def points(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """n points on the ellipse and their outward unit normals."""
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        c, s = np.cos(self.angle), np.sin(self.angle)
        rot = np.array([[c, -s], [s, c]])
        local = np.column_stack([self.a * np.cos(th), self.b * np.sin(th)])
        nrm = np.column_stack([self.b * np.cos(th), self.a * np.sin(th)])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        return local @ rot.T + [self.cx, self.cy], nrm @ rot.T


def residuals(Q: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sampson (first-order geometric) distance in px of points to the conic."""
    X = np.column_stack([pts, np.ones(len(pts))])
    QX = X @ Q
    return np.abs(np.sum(QX * X, axis=1)) / (2 * np.linalg.norm(QX[:, :2], axis=1) + 1e-12)


def fit(pts: np.ndarray) -> Ellipse:
    """Direct least-squares ellipse (always an ellipse) on points centred for precision."""
    mu = pts.mean(axis=0)
    e = Ellipse.from_box(cv2.fitEllipseDirect((pts - mu).astype(np.float32)))
    return Ellipse(e.cx + mu[0], e.cy + mu[1], e.a, e.b, e.angle)


def ransac(pts: np.ndarray, order: np.ndarray, thresh: float, rng: np.random.Generator,
           iters: int = 200, sectors: int = 8) -> tuple[Ellipse, np.ndarray]:
    """Robust ellipse: minimal samples drawn one per angular sector (``order`` = angle of each point)."""
    n = len(pts)
    if n < 2 * sectors:
        raise ValueError("too few points")
    bins = np.minimum((order % (2 * np.pi)) / (2 * np.pi) * sectors, sectors - 1).astype(int)
    groups = [np.nonzero(bins == k)[0] for k in range(sectors)]
    groups = [g for g in groups if len(g)]
    best, best_count = None, -1
    for _ in range(iters):
        idx = np.array([g[rng.integers(len(g))] for g in groups])
        try:
            e = fit(pts[idx])
        except cv2.error:
            continue
        if not (np.isfinite(e.a) and e.b > 1):
            continue
        inl = residuals(e.conic(), pts) < thresh
        if inl.sum() > best_count:
            best, best_count = inl, int(inl.sum())
    if best is None or best_count < 6:
        raise ValueError("no consensus")
    for _ in range(2):
        e = fit(pts[best])
        best = residuals(e.conic(), pts) < thresh
    return fit(pts[best]), best
