"""Film check: the soap film's neck radius from its silhouette between two coaxial rings, beside the catenoid.

With both rings measured in 3D and the camera pose known, the film between them is modelled by the one-parameter
family of waisted profiles through both rings, r_a(s) = a cosh((s - s0) / c), where c and s0 follow from
r_a(0) = r0 and r_a(h) = r1 (s: height above the lower ring along the axis). The catenoid is the member with c = a.
For a candidate neck radius a the film's silhouette in the photo is predicted exactly: the contour generator of the
surface of revolution seen from the camera centre, projected through the calibrated camera. Profiles are sampled
across the silhouette predicted for the expected catenoid; for each candidate a, the signed edge strength (derivative
of Gaussian, in units of the image noise) is read where a's silhouette crosses each profile. Samples on or near the
wires, inside the rings' openings, on glare blobs or outside the photo are masked. A coarse search over a (expected
+/- 20 %) maximises the mean capped squared edge strength over clear profiles; the fine search (+/- 4 % around it)
maximises the summed score over one fixed set of profiles clear for the whole band, so masks cannot pull the fit.
The uncertainty is a delete-one-block jackknife over profile blocks plus a 0.3 px pose floor. The measurement is
refused (``neck_radius`` NaN, ``reason`` set) when the silhouette near the neck is hidden or too short on either
side, the edge is too weak (no film, or too faint), a rival neck scores alike, the peak is at the end of the search,
the two sides of the film disagree, or the result is too uncertain (> 1 %).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.optimize import brentq, minimize_scalar
from scipy.spatial import cKDTree

from occa_build.opencv import cv2
from . import ellipse, profiles
from .calibrate import Calibration, Pose
from .metric import plane_basis
from .rings import NominalRing, _Camera
from .solve import RingFrame

N_HEIGHTS = 112                 # profiles per side of the film
S_RANGE = (0.04, 0.96)          # heights sampled, fraction of the ring separation
A_RANGE = (0.45, 0.995)         # neck radii searched, fraction of the smaller ring radius
N_GRID = 400
STEP_PX = 0.5
EDGE_SIGMA_PX = 1.0
SEARCH = 0.2                    # necks searched: expected catenoid +/- 20 %
BAND = 0.04                     # fine search: coarse neck +/- 4 %
MAX_HALF_PX = 80.0
WIRE_MARGIN_PX = 4.5
GLARE_LEVEL = 40.0
GLARE_MARGIN_PX = 12
SCORE_CAP = 16.0
MIN_PROFILES = 40               # usable profiles at the fitted silhouette
MIN_PER_SIDE = 8 
MIN_PEAK_Z = 15.0               # detection: score peak above the no-film background, in its noise units
MIN_CONTRAST_RATIO = 1.5        # ambiguity: peak over the best score away from it
MAX_REL_SIGMA = 0.01
MAX_SIDE_SIGMAS = 4.0
JACKKNIFE_BLOCKS = 8
POSE_FLOOR_PX = 0.3


@dataclass(frozen=True)
class FilmResult:
    """Film neck radius (mm) measured from one photo, and the catenoid value expected from the measured rings.

    ``neck_radius`` is NaN when the measurement was refused; ``reason`` then says why. ``quality`` is "good",
    "fair" (measured, but see ``flags``) or "refused". ``neck_sigma`` is one standard deviation (mm).
    """

    neck_radius: float
    neck_sigma: float
    expected_neck: float | None
    n_points: int
    flags: tuple[str, ...]
    quality: str = "refused"
    reason: str | None = None
    sides: tuple[float, float] = (float("nan"), float("nan"))
    edge_snr: float = float("nan")

    @property
    def measured(self) -> bool:
        """True when a neck radius was measured (not refused)."""
        return bool(np.isfinite(self.neck_radius))

    @property
    def deviation(self) -> float:
        """Measured / expected - 1 (NaN when refused or no film is expected)."""
        return self.neck_radius / self.expected_neck - 1 if self.expected_neck and self.measured else float("nan")

    def to_dict(self) -> dict:
        """Plain data; a refused measurement has ``neck_radius`` None and a ``reason``."""
        f = lambda v: None if v is None or not np.isfinite(v) else round(float(v), 6)  # noqa: E731
        return {"neck_radius": f(self.neck_radius), "neck_sigma": f(self.neck_sigma),
                "expected_neck": f(self.expected_neck), "deviation": f(self.deviation), "n_points": self.n_points,
                "quality": self.quality, "reason": self.reason, "sides": [f(v) for v in self.sides],
                "edge_snr": f(self.edge_snr), "flags": list(self.flags)}


def _refused(reason: str, expected: float | None, n: int = 0, flags: tuple[str, ...] = ()) -> FilmResult:
    nan = float("nan")
    return FilmResult(nan, nan, expected, n, flags, "refused", reason)


class _Model:
    """Axis frame of the two rings and the waisted-profile family r_a(s) = a cosh((s - s0(a)) / c(a))."""

    def __init__(self, lo: RingFrame, hi: RingFrame) -> None:
        self.A = np.asarray(lo.centre, float)
        axis = np.asarray(hi.centre, float) - self.A
        self.h = float(np.linalg.norm(axis))
        self.w = axis / self.h
        self.u, self.v = plane_basis(self.w)
        self.r0, self.r1 = float(lo.radius), float(hi.radius)
        self.rmin = min(self.r0, self.r1)
        self.expected = self._catenoid()

    def params(self, a: float) -> tuple[float, float]:
        """c and s0 of the family member with neck radius a (< both ring radii)."""
        g0, g1 = np.arccosh(self.r0 / a), np.arccosh(self.r1 / a)
        c = self.h / (g0 + g1)
        return c, c * g0

    def radius(self, a: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s0 = self.params(a)
        x = (np.asarray(s, float) - s0) / c
        return a * np.cosh(x), a / c * np.sinh(x)

    def _catenoid(self) -> float | None:
        """Neck of the stable catenoid through both rings (waist between them), None beyond the Goldschmidt limit."""
        f = lambda a: np.log(a) + np.log(np.arccosh(self.r0 / a) + np.arccosh(self.r1 / a)) - np.log(self.h)  # noqa
        lo, hi = 1e-6 * self.rmin, self.rmin * (1 - 1e-12)
        res = minimize_scalar(lambda a: -f(a), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
        if f(res.x) < 0:
            return None
        return float(brentq(f, res.x, hi, xtol=1e-12)) if f(hi) < 0 else None

    def contour(self, a: float, s: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contour-generator points (2, n, 3) of r_a at heights s seen from C, and where they exist (2, n)."""
        r, dr = self.radius(a, s)
        D = self.A - C
        Du, Dv, Dw = D @ self.u, D @ self.v, D @ self.w
        rho, phi0 = np.hypot(Du, Dv), np.arctan2(Dv, Du)
        # (P - C) . N = 0 with P = A + s w + r e(phi), N = e(phi) - r' w:  rho cos(phi - phi0) = r' (Dw + s) - r
        rhs = (dr * (Dw + s) - r) / rho
        ok = np.abs(rhs) < 0.999
        out = []
        for sgn in (1, -1):
            phi = phi0 + sgn * np.arccos(np.clip(rhs, -1, 1))
            e = np.cos(phi)[:, None] * self.u + np.sin(phi)[:, None] * self.v
            out.append(self.A + s[:, None] * self.w + r[:, None] * e)
        return np.stack(out), np.stack([ok, ok])


def _project(X: np.ndarray, pose: Pose, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Xc = X @ pose.R.T + pose.t
    q = Xc @ K.T
    return q[..., :2] / q[..., 2:], Xc[..., 2]


def _ring_pixels(frame: RingFrame, model: _Model, pose: Pose, K: np.ndarray, n: int = 1440) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    X = np.asarray(frame.centre) + frame.radius * (np.cos(th)[:, None] * model.u + np.sin(th)[:, None] * model.v)
    return _project(X, pose, K)[0]


def _inside(ring_uv: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Points inside the (exact) image conic of a ring."""
    Q = ellipse.fit(ring_uv).conic()
    X = np.column_stack([pts, np.ones(len(pts))])
    return np.sum((X @ Q) * X, axis=1) < 0


def _glare_mask(gray: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Blobs far brighter than their surroundings and wider than a film rim, dilated by their flanks (ROI mask)."""
    x0, y0, x1, y1 = box
    roi = np.clip(gray[y0:y1, x0:x1], 0, 255).astype(np.uint8)
    bg = cv2.medianBlur(roi, 41)
    bright = ((roi.astype(np.float32) - bg) > GLARE_LEVEL).astype(np.uint8)
    disc = lambda d: cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))  # noqa: E731
    bright = cv2.morphologyEx(bright, cv2.MORPH_OPEN, disc(7))
    return cv2.dilate(bright, disc(2 * GLARE_MARGIN_PX + 1)).astype(bool)


class _Scan:
    """Profiles across the silhouette predicted for a reference neck, and how the silhouette moves with a."""

    def __init__(self, gray, cam: _Camera, pose: Pose, model: _Model, rings_uv: list[np.ndarray], wire_px: float,
                 a_grid: np.ndarray, a_ref: float) -> None:
        K, C = cam.K, pose.camera_centre
        s = np.linspace(*S_RANGE, N_HEIGHTS) * model.h
        P, ok = model.contour(a_ref, s, C)
        uv, depth = _project(P, pose, K)                                 # (2, n, 2)
        tang = np.gradient(uv, axis=1)
        nrm = np.stack([tang[..., 1], -tang[..., 0]], axis=-1)
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True) + 1e-12
        axis_uv = _project(model.A + s[:, None] * model.w, pose, K)[0]
        flip = np.sum((uv - axis_uv[None]) * nrm, axis=-1) < 0          # outward = away from the axis
        nrm[flip] *= -1
        # offset of the silhouette of every grid member along each reference profile
        off = np.empty((len(a_grid), 2, len(s)))
        okg = np.empty((len(a_grid), 2, len(s)), bool)
        for k, a in enumerate(a_grid):
            Pa, okg[k] = model.contour(a, s, C)
            off[k] = np.sum((_project(Pa, pose, K)[0] - uv) * nrm, axis=-1)
        okg &= ok[None]
        self.s, self.side = np.tile(s, 2), np.repeat([0, 1], len(s))
        self.uv, self.nrm = uv.reshape(-1, 2), nrm.reshape(-1, 2)
        self.off = off.reshape(len(a_grid), -1)
        self.a_grid = a_grid
        half = float(np.clip(np.max(np.abs(self.off[okg.reshape(len(a_grid), -1)])) if okg.any() else 10.0,
                             6.0, MAX_HALF_PX)) + 6.0
        pts_d = cam.distort(self.uv)
        nrm_d = cam.distort(self.uv + self.nrm) - pts_d
        nrm_d /= np.linalg.norm(nrm_d, axis=1, keepdims=True)
        prof, x = profiles.sample(gray, pts_d, nrm_d, half, STEP_PX)
        grid_d = (pts_d[:, None, :] + x[None, :, None] * nrm_d[:, None, :]).reshape(-1, 2)
        grid = cam.undistort(grid_d)
        bad = (prof < 0).ravel()
        tree = cKDTree(np.vstack(rings_uv))                              # wire and its glint
        dist, _ = tree.query(grid, distance_upper_bound=wire_px + 10)
        bad |= dist < wire_px / 2 + WIRE_MARGIN_PX
        for ring in rings_uv:                                            # film seen through a ring opening
            bad |= _inside(ring, grid)
        h, w = gray.shape[:2]
        lo = np.clip(np.floor(grid_d.min(axis=0)).astype(int) - 30, 0, [w - 1, h - 1])
        hi = np.clip(np.ceil(grid_d.max(axis=0)).astype(int) + 30, lo + 1, [w, h])
        glare = _glare_mask(gray, (lo[0], lo[1], hi[0], hi[1]))
        gi = np.clip(np.round(grid_d).astype(int) - lo, 0, np.array(glare.shape[::-1]) - 1)
        bad |= glare[gi[:, 1], gi[:, 0]]
        self.glare_fraction = float(glare.mean())
        bad = bad.reshape(prof.shape)
        grad = gaussian_filter1d(np.where(prof < 0, 0, prof), EDGE_SIGMA_PX / STEP_PX, axis=1, order=1) / STEP_PX
        good = ~bad
        noise = 1.4826 * np.median(np.abs(grad[good] - np.median(grad[good]))) if good.sum() > 50 else np.inf
        self.noise = float(max(noise, 0.05))
        self.x, self.prof, self.grad, self.bad = x, prof, grad, bad
        okg = okg.reshape(len(a_grid), -1)
        j = (self.off - x[0]) / STEP_PX
        inside = (j >= 2) & (j <= len(x) - 3)
        j0 = np.clip(np.floor(j).astype(int), 0, len(x) - 2)
        f = np.clip(j - j0, 0, 1)
        rows = np.arange(len(self.s))[None]
        self.z = ((1 - f) * grad[rows, j0] + f * grad[rows, j0 + 1]) / self.noise
        near_bad = maximum_filter1d(bad.astype(np.uint8), int(2 * 2 * EDGE_SIGMA_PX / STEP_PX) + 1, axis=1) > 0
        self.valid = okg & inside & ~near_bad[rows, j0] & ~near_bad[rows, j0 + 1]
        self.contrib = np.minimum(self.z ** 2, SCORE_CAP) - 1.0
        # information about a carried by each profile: squared silhouette motion per mm of neck radius
        self.dxda = np.abs(np.gradient(self.off, a_grid, axis=0)).mean(axis=0)
        self.px_per_mm = float(K[0, 0] / np.median(depth))

    def usable(self, band: np.ndarray) -> np.ndarray:
        """Profiles on which the silhouette of every neck in the band lies in clear samples."""
        return self.valid[band].all(axis=0)

    def coarse(self) -> np.ndarray:
        """Mean capped edge score per neck over the profiles clear at that neck (NaN where too few)."""
        n = self.valid.sum(axis=1)
        return np.where(n >= MIN_PROFILES, np.sum(np.where(self.valid, self.contrib, 0), axis=1) / np.maximum(n, 1),
                        np.nan)

    def peak(self, band: np.ndarray, cols: np.ndarray) -> tuple[float, np.ndarray]:
        """Neck in the band maximising the summed score of the profiles cols (sub-grid parabolic peak)."""
        score = self.contrib[np.ix_(band, cols)].sum(axis=1)
        ag = self.a_grid[band]
        k = int(np.clip(np.argmax(score), 1, len(score) - 2))
        ym, y0, yp = score[k - 1], score[k], score[k + 1]
        den = ym - 2 * y0 + yp
        d = float(np.clip(0.5 * (ym - yp) / den, -0.5, 0.5)) if den < 0 else 0.0
        return float(ag[k] + d * (ag[1] - ag[0])), score

    def offset(self, a: float, idx: np.ndarray) -> np.ndarray:
        g = self.a_grid
        k = np.clip(np.searchsorted(g, a) - 1, 0, len(g) - 2)
        f = (a - g[k]) / (g[k + 1] - g[k])
        return (1 - f) * self.off[k, idx] + f * self.off[k + 1, idx]


def measure_film(gray: np.ndarray, pose: Pose, calib: Calibration, frames: list[RingFrame],
                 noms: list[NominalRing], name: str) -> FilmResult:
    """Film neck radius between the first two rings of one photo; refusals and doubts become reasons and flags."""
    if len(frames) < 2 or not all(np.isfinite(f.radius) for f in frames[:2]):
        return _refused(f"{name}: film check needs two measured rings", None)
    (lo, nlo), (hi, nhi) = sorted(zip(frames[:2], noms[:2]), key=lambda p: p[0].centre[2])
    model = _Model(lo, hi)
    exp = model.expected
    cam = _Camera(calib)
    K = cam.K
    rings_uv = [_ring_pixels(f, model, pose, K) for f in (lo, hi)]
    depth = float((np.asarray(lo.centre) @ pose.R.T + pose.t)[2])
    wire_px = max(nlo.wire_mm, nhi.wire_mm) * K[0, 0] / depth
    a_ref = exp if exp is not None else 0.8 * model.rmin
    a_grid = np.linspace(max(A_RANGE[0] * model.rmin, (1 - SEARCH) * a_ref),
                         min(A_RANGE[1] * model.rmin, (1 + SEARCH) * a_ref), N_GRID)
    scan = _Scan(np.asarray(gray, np.float32), cam, pose, model, rings_uv, wire_px, a_grid, a_ref)
    side = scan.side
    coarse = scan.coarse()
    if not np.any(np.isfinite(coarse)):
        n = int(scan.valid.sum(axis=1).max())
        return _refused(f"{name}: film silhouette not visible between the rings in this view (at most {n} profiles "
                        f"clear of wire and glare); photograph the film from the side", exp, n)
    kc = int(np.nanargmax(coarse))
    ac = float(a_grid[kc])
    band = np.abs(a_grid - ac) <= BAND * ac
    used = scan.usable(band)
    counts = [int(np.sum(used & (side == i))) for i in (0, 1)]
    info = [float(np.sum(scan.dxda[used & (side == i)] ** 2)) for i in (0, 1)]
    full = float(np.max(scan.dxda)) ** 2 * MIN_PER_SIDE
    n = sum(counts)
    if min(info) < full or n < MIN_PROFILES:
        return _refused(f"{name}: film silhouette near the neck not visible in this view ({counts[0]} + {counts[1]} "
                        f"usable profiles on its two sides, clear of wire and glare); photograph the film from the "
                        f"side", exp, n)
    cols = np.nonzero(used)[0]
    a, score = scan.peak(band, cols)
    k = int(np.argmax(score))
    peak_z = float(score[k] / np.sqrt(2 * n))
    away = np.abs(a_grid - ac) > max(0.03 * ac, 4 / max(np.max(scan.dxda), 1e-6))
    rival = float(np.nanmax(coarse[away])) if np.any(np.isfinite(coarse[away])) else 0.0
    if peak_z < MIN_PEAK_Z:
        return _refused(f"{name}: no film edge found (edge score {peak_z:.1f}, need {MIN_PEAK_Z:g}); film "
                        f"absent or too faint", exp, n)
    if kc < 2 or kc > len(a_grid) - 3 or k < 1 or k > len(score) - 2:
        return _refused(f"{name}: film edge found only at the end of the searched necks "
                        f"({a_grid[0]:.1f}-{a_grid[-1]:.1f} mm)", exp, n)
    if rival > 0 and coarse[kc] < MIN_CONTRAST_RATIO * rival:
        return _refused(f"{name}: film edge ambiguous (neck {ac:.2f} mm or "
                        f"{a_grid[away][np.nanargmax(coarse[away])]:.2f} mm score alike)", exp, n)
    # jackknife over contiguous blocks of profiles along each side
    cols = np.nonzero(used)[0]
    blocks = np.zeros(len(side), int) - 1
    for i in (0, 1):
        c = cols[side[cols] == i]
        blocks[c] = i * (JACKKNIFE_BLOCKS // 2) + np.arange(len(c)) * (JACKKNIFE_BLOCKS // 2) // len(c)
    reps = np.array([scan.peak(band, cols[blocks[cols] != b])[0] for b in range(JACKKNIFE_BLOCKS)])
    g = JACKKNIFE_BLOCKS
    jk = float(np.sqrt((g - 1) / g * np.sum((reps - reps.mean()) ** 2)))
    da = 0.01 * a
    dxda = float(np.median(np.abs(scan.offset(min(a + da, a_grid[-1]), cols) - scan.offset(a, cols))) / da)
    sigma = float(np.hypot(jk, POSE_FLOOR_PX / max(dxda, 1e-6)))
    sides = tuple(scan.peak(band, cols[side[cols] == i])[0] for i in (0, 1))
    if abs(sides[0] - sides[1]) > max(MAX_SIDE_SIGMAS * sigma * np.sqrt(2), 0.015 * a):
        return _refused(f"{name}: the two sides of the film disagree (neck {sides[0]:.2f} vs {sides[1]:.2f} mm)",
                        exp, n)
    if sigma > MAX_REL_SIGMA * a:
        return _refused(f"{name}: film neck too uncertain ({a:.2f} +/- {sigma:.2f} mm)", exp, n)
    flags: list[str] = []
    if exp is None:
        flags.append(f"{name}: no stable catenoid expected for these rings (beyond the Goldschmidt limit)")
    elif abs(a / exp - 1) > max(3 * sigma / exp, 0.02):
        flags.append(f"{name}: film neck {a:.2f} mm is {a / exp - 1:+.1%} from the relaxed catenoid ({exp:.2f} mm)")
    return FilmResult(a, sigma, exp, n, tuple(flags), "fair" if flags else "good", None,
                      (float(sides[0]), float(sides[1])), peak_z)
