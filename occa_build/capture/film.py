"""Film check: the soap film's neck radius from its outline between two coaxial rings, beside the expected catenoid.

The outline of a surface of revolution is where view rays graze it. Between the rings the film's radius profile
is modelled as r_k(s) = lin(s) + k * (cat(s) - lin(s)) (lin: straight line between the ring radii, cat: the expected
catenoid), k is fitted so that every outline ray just touches the surface, and the neck is min r_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import minimize_scalar

from . import profiles
from .calibrate import Calibration, Pose
from .catenoid import neck_radius, profile
from .metric import plane_basis, rays
from .ellipse import fit
from .rings import NominalRing, _Camera, predict
from .solve import RingFrame

MIN_POINTS = 20
MIN_FILM_CONTRAST = 6.0


@dataclass(frozen=True)
class FilmResult:
    """Measured film neck radius (mm) and the catenoid value expected from the measured rings."""

    neck_radius: float
    neck_sigma: float
    expected_neck: float | None
    n_points: int
    flags: tuple[str, ...]

    @property
    def deviation(self) -> float:
        """Measured / expected - 1 (NaN when no film is expected)."""
        return self.neck_radius / self.expected_neck - 1 if self.expected_neck else float("nan")

    def to_dict(self) -> dict:
        """Plain data."""
        f = lambda v: None if v is None or not np.isfinite(v) else round(float(v), 6)  # noqa: E731
        return {"neck_radius": f(self.neck_radius), "neck_sigma": f(self.neck_sigma),
                "expected_neck": f(self.expected_neck), "deviation": f(self.deviation), "n_points": self.n_points,
                "flags": list(self.flags)}


class _Model:
    """Axis frame and radius profiles of the film between the lower and upper ring."""

    def __init__(self, lo: RingFrame, hi: RingFrame) -> None:
        self.A = np.asarray(lo.centre, float)
        axis = np.asarray(hi.centre, float) - self.A
        self.h = float(np.linalg.norm(axis))
        self.w = axis / self.h
        self.u, self.v = plane_basis(self.w)
        self.r0, self.r1 = lo.radius, hi.radius
        self.expected = neck_radius((self.r0 + self.r1) / 2, self.h)

    def lin(self, s: np.ndarray) -> np.ndarray:
        return self.r0 + (self.r1 - self.r0) * s / self.h

    def bump(self, s: np.ndarray) -> np.ndarray:
        if self.expected is None:
            return -0.5 * (self.r0 + self.r1) * 4 * (s / self.h) * (1 - s / self.h) * 0.3
        r, _ = profile(self.expected, s, self.h / 2)
        return r - (self.r0 + self.r1) / 2

    def outline(self, C: np.ndarray, s: np.ndarray, k: float) -> np.ndarray:
        """Contour-generator points (2, n, 3) of r_k at axial positions s, seen from camera centre C."""
        ds = 1e-3 * self.h
        r = self.lin(s) + k * self.bump(s)
        dr = (self.lin(s + ds) + k * self.bump(s + ds) - self.lin(s - ds) - k * self.bump(s - ds)) / (2 * ds)
        D = self.A - C
        Du, Dv, Dw = D @ self.u, D @ self.v, D @ self.w
        rho, phi0 = np.hypot(Du, Dv), np.arctan2(Dv, Du)
        rhs = np.clip((dr * (Dw + s) - r) / rho, -1, 1)
        out = []
        for sgn in (1, -1):
            phi = phi0 + sgn * np.arccos(rhs)
            e = np.cos(phi)[:, None] * self.u + np.sin(phi)[:, None] * self.v
            out.append(self.A + s[:, None] * self.w + r[:, None] * e)
        return np.stack(out)


def _outline_points(gray, cam: _Camera, pose: Pose, model: _Model, wire_conics, wire_px: float) -> np.ndarray:
    """Undistorted pixels where the film outline (edge of the faint film) crosses profiles."""
    C = pose.camera_centre
    s = np.linspace(0.22, 0.78, 48) * model.h
    P = model.outline(C, s, 1.0).reshape(-1, 3)
    axis_pts = np.tile(model.A + s[:, None] * model.w, (2, 1))
    project = lambda X: (lambda q: q[:, :2] / q[:, 2:])((X @ pose.R.T + pose.t) @ cam.K.T)  # noqa: E731
    uv, ax = project(P), project(axis_pts)
    nrm = uv - ax
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    px_per_mm = cam.K[0, 0] / np.median((P @ pose.R.T + pose.t)[:, 2])
    half = max(0.3 * (model.r0 + model.r1) / 2 * px_per_mm, 10.0)
    pts_d = cam.distort(uv)
    nrm_d = cam.distort(uv + nrm) - pts_d
    nrm_d /= np.linalg.norm(nrm_d, axis=1, keepdims=True)
    prof, off = profiles.sample(gray, pts_d, nrm_d, half, 0.5)
    grid = cam.undistort((pts_d[:, None, :] + off[None, :, None] * nrm_d[:, None, :]).reshape(-1, 2))
    X = np.column_stack([grid, np.ones(len(grid))])
    near_wire = np.zeros(len(grid), bool)
    for Q in wire_conics:
        QX = X @ Q
        d = np.abs(np.sum(QX * X, axis=1)) / (2 * np.linalg.norm(QX[:, :2], axis=1) + 1e-12)
        near_wire |= d < wire_px + 3
    near_wire = near_wire.reshape(prof.shape)
    dev = np.abs(gaussian_filter1d(prof, 1.0, axis=1) - np.median(prof[:, -8:], axis=1, keepdims=True))
    dev[near_wire] = 0
    peak = dev.max(axis=1)
    above = dev > peak[:, None] / 2
    j = prof.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1)
    rows = np.arange(len(j))
    jn = np.minimum(j + 1, prof.shape[1] - 1)
    d0, d1 = dev[rows, j], dev[rows, jn]
    x = off[j] + 0.5 * (d0 - peak / 2) / np.where(d0 - d1 == 0, 1e-9, d0 - d1)
    valid = (peak > MIN_FILM_CONTRAST) & (j < prof.shape[1] - 9) & (prof.min(axis=1) >= 0) & ~near_wire[rows, j]
    return cam.undistort(pts_d + x[:, None] * nrm_d)[valid]


def _fit_k(uv: np.ndarray, cam: _Camera, pose: Pose, model: _Model) -> tuple[float, float]:
    """Profile weight k making outline rays tangent to r_k, and the robust RMS miss (mm)."""
    d = rays(uv, cam.K, pose.R)
    C = pose.camera_centre
    ds = d @ model.w
    t = (np.linspace(-0.1, 1.1, 240)[None] * model.h - ((C - model.A) @ model.w)) / ds[:, None]
    Pt = C + t[..., None] * d[:, None, :]
    s = (Pt - model.A) @ model.w
    rho = np.linalg.norm(Pt - model.A - s[..., None] * model.w, axis=2)
    inside = (s >= 0.05 * model.h) & (s <= 0.95 * model.h)
    lin, bump = model.lin(s), model.bump(s)

    def miss(k: float) -> np.ndarray:
        return np.where(inside, rho - lin - k * bump, np.inf).min(axis=1)

    def cost(k: float) -> float:
        m = miss(k)
        return float(np.sum(np.sqrt(1 + (m / 0.5) ** 2) - 1))

    k = minimize_scalar(cost, bounds=(-1.0, 3.0), method="bounded", options={"xatol": 1e-5}).x
    m = miss(k)
    return float(k), float(np.sqrt(np.median(m ** 2)))


def _neck(model: _Model, k: float) -> float:
    s = np.linspace(0, model.h, 2001)
    return float(np.min(model.lin(s) + k * model.bump(s)))


def measure_film(gray: np.ndarray, pose: Pose, calib: Calibration, frames: list[RingFrame],
                 noms: list[NominalRing], name: str) -> FilmResult:
    """Film neck radius between the first two rings of one photo; problems become flags, not errors."""
    nan = float("nan")
    if len(frames) < 2 or not all(np.isfinite(f.radius) for f in frames[:2]):
        return FilmResult(nan, nan, None, 0, ("film check needs two measured rings",))
    lo, hi = sorted(frames[:2], key=lambda f: f.centre[2])
    model = _Model(lo, hi)
    cam = _Camera(calib)
    wire_conics, wire_px = [], 2.0
    for f, nom in zip(frames[:2], noms[:2]):
        uv, depth = predict(NominalRing(f.radius, tuple(f.centre), nom.normal), pose, cam.K, 360)
        wire_conics.append(fit(uv).conic())
        wire_px = max(wire_px, nom.wire_mm * cam.K[0, 0] / float(np.median(depth)))
    uv = _outline_points(gray, cam, pose, model, wire_conics, wire_px)
    if len(uv) < MIN_POINTS:
        return FilmResult(nan, nan, model.expected, len(uv), (f"{name}: film outline not found ({len(uv)} points)",))
    k, rms = _fit_k(uv, cam, pose, model)
    blocks = np.arange(len(uv)) % 8
    reps = [_neck(model, _fit_k(uv[blocks != b], cam, pose, model)[0]) for b in range(8)]
    sigma = float(np.sqrt(7 / 8 * np.sum((np.array(reps) - np.mean(reps)) ** 2)))
    flags = [] if rms < 1.0 else [f"{name}: film outline fits poorly (RMS {rms:.2f} mm)"]
    return FilmResult(_neck(model, k), sigma, model.expected, len(uv), tuple(flags))
