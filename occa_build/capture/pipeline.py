"""Top-level capture: photos of rings beside a ChArUco board -> measured rings in board-frame millimetres."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from occa_build.opencv import cv2
from .board import BoardSpec
from .calibrate import Calibration, Pose, detect_board, focal_from_views, solve_pose
from .combine import multi_view, weighted
from .errors import CaptureError
from .film import FilmResult, measure_film
from .imageio import DEFAULT_MAX_PIXELS, decode_image
from .overlay import overlay_png
from .rings import NominalRing, RingImage, _Camera, find_rings
from .solve import RingFrame, plan, solve_frame

MAX_BOARD_RMS_FLAG_PX = 0.5


@dataclass(frozen=True)
class RingResult:
    """One measured ring (board frame, mm); sigma are one-standard-deviation estimates."""

    index: int
    centre: tuple[float, float, float]
    normal: tuple[float, float, float]
    radius: float
    radius_sigma: float
    centre_sigma: tuple[float, float, float]
    nominal_radius: float
    method: str
    photos_used: int
    rms_mm: float


@dataclass(frozen=True)
class Separation:
    """Distance between the centres of two rings (1-based indices)."""

    rings: tuple[int, int]
    distance: float
    sigma: float


@dataclass(frozen=True)
class FrameRing:
    """Per-photo values of one ring and its cross-checks."""

    centre: tuple[float, float, float]
    radius: float
    tilt_deg: float
    twin_deg: float
    conic_offset_mm: float
    coverage: float
    inlier_fraction: float
    flags: tuple[str, ...]


@dataclass(frozen=True)
class FrameResult:
    """What was measured in one photo; ``accepted`` frames contribute to the result."""

    name: str
    sha256: str
    image_size: tuple[int, int]
    board_corners: int
    board_rms_px: float
    camera_centre: tuple[float, float, float]
    rings: tuple[FrameRing, ...]
    flags: tuple[str, ...]
    accepted: bool
    overlay_png: bytes = field(repr=False)
    film: FilmResult | None = None


@dataclass(frozen=True)
class CaptureResult:
    """Measured rings, separations, per-photo details and the calibration used."""

    rings: tuple[RingResult, ...]
    separations: tuple[Separation, ...]
    frames: tuple[FrameResult, ...]
    calibration: Calibration
    film: FilmResult | None
    ok: bool

    def to_dict(self) -> dict:
        """Plain JSON-ready data (overlays omitted)."""
        r6 = lambda v: [round(float(x), 6) for x in v]  # noqa: E731
        return {
            "ok": self.ok,
            "rings": [{"index": r.index, "centre": r6(r.centre), "normal": r6(r.normal), "radius": round(r.radius, 6),
                       "radius_sigma": round(r.radius_sigma, 6), "centre_sigma": r6(r.centre_sigma),
                       "nominal_radius": r.nominal_radius, "method": r.method, "photos_used": r.photos_used,
                       "rms_mm": round(r.rms_mm, 6)} for r in self.rings],
            "separations": [{"rings": list(s.rings), "distance": round(s.distance, 6), "sigma": round(s.sigma, 6)}
                            for s in self.separations],
            "frames": [{"name": f.name, "sha256": f.sha256, "image_size": list(f.image_size),
                        "board_corners": f.board_corners, "board_rms_px": round(f.board_rms_px, 4),
                        "camera_centre": r6(f.camera_centre), "accepted": f.accepted, "flags": list(f.flags),
                        "rings": [{"centre": r6(g.centre), "radius": round(g.radius, 6), "tilt_deg": round(g.tilt_deg, 4),
                                   "twin_deg": round(g.twin_deg, 2), "conic_offset_mm": round(g.conic_offset_mm, 4),
                                   "coverage": round(g.coverage, 4), "inlier_fraction": round(g.inlier_fraction, 4),
                                   "flags": list(g.flags)} for g in f.rings],
                        "film": f.film.to_dict() if f.film else None} for f in self.frames],
            "calibration": {"K": np.asarray(self.calibration.K).round(6).tolist(),
                            "dist": r6(np.ravel(self.calibration.dist)), "source": self.calibration.source},
            "film": self.film.to_dict() if self.film else None,
        }


def _gray(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def _decode_all(photos: Sequence[tuple[str, bytes]], max_pixels: int) -> list[tuple[str, bytes, np.ndarray]]:
    if not photos:
        raise CaptureError("capture: no photos given")
    out = [(name, data, decode_image(data, name, max_pixels)) for name, data in photos]
    sizes = {img.shape[1::-1] for _, _, img in out}
    if len(sizes) > 1:
        raise CaptureError(f"{out[0][0]}: photos differ in size {sorted(sizes)}; use one camera setting")
    return out


def _calibration(decoded, board: BoardSpec, calib: Calibration | None):
    size = decoded[0][2].shape[1::-1]
    if calib is not None:
        if tuple(calib.image_size) != tuple(size):
            raise CaptureError(f"{decoded[0][0]}: photo is {size[0]}x{size[1]} but the calibration is for "
                               f"{calib.image_size[0]}x{calib.image_size[1]}")
        views = [detect_board(_gray(img), board, name, calib) for name, _, img in decoded]
        return calib, views
    views = [detect_board(_gray(img), board, name) for name, _, img in decoded]
    return focal_from_views(views, size), views


def capture(photos: Sequence[tuple[str, bytes]], board: BoardSpec, nominal_rings: Sequence[NominalRing],
            calib: Calibration | None = None, max_pixels: int = DEFAULT_MAX_PIXELS,
            check_film: bool = False) -> CaptureResult:
    """Measure rings from photos that show them beside a flat ChArUco board; deterministic in its inputs.

    Rings are assumed parallel to their nominal normal (default: parallel to the board). Heights come from
    ``plane_known`` rings, from coaxiality with one, or from photos taken at two or more positions.
    """
    noms = list(nominal_rings)
    if not noms:
        raise CaptureError("capture: no nominal rings given")
    decoded = _decode_all(photos, max_pixels)
    how = plan(noms, len(decoded))
    cal, views = _calibration(decoded, board, calib)
    cam = _Camera(cal)
    K = cam.K
    labels = [f"ring {i + 1}" for i in range(len(noms))]
    per_frame: list[tuple[Pose, list[RingImage], list[RingFrame], np.ndarray]] = []
    frames: list[FrameResult] = []
    for k, ((name, data, img), view) in enumerate(zip(decoded, views)):
        pose = solve_pose(view, cal, name)
        gray = _gray(img).astype(np.float32)
        found = find_rings(gray, noms, pose, cal, name, labels, seed=1009 * k)
        rframes, seps = solve_frame(found, noms, how, K, pose)
        flags = [f"{lab}: {fl}" for lab, rf in zip(labels, rframes) for fl in rf.flags]
        if pose.rms_px > MAX_BOARD_RMS_FLAG_PX:
            flags.append(f"board reprojection RMS {pose.rms_px:.2f} px")
        film = measure_film(gray, pose, cal, rframes, noms, name) if check_film else None
        per_frame.append((pose, found, rframes, seps))
        frames.append(FrameResult(
            name, hashlib.sha256(data).hexdigest(), tuple(img.shape[1::-1]), pose.n_corners, pose.rms_px,
            tuple(float(v) for v in pose.camera_centre),
            tuple(FrameRing(tuple(float(v) for v in rf.centre), rf.radius, rf.tilt_deg, rf.twin_deg, rf.conic_offset_mm,
                            f.coverage, f.inlier_fraction, rf.flags) for rf, f in zip(rframes, found)),
            tuple(flags), not flags,
            overlay_png(img, pose, cal, view.img, found, [f"{lab} R{rf.radius:.2f}" for lab, rf in zip(labels, rframes)],
                        cam.distort), film))
    use = [i for i, f in enumerate(frames) if f.accepted] or list(range(len(frames)))
    rings = _combine_rings(noms, how, [per_frame[i] for i in use])
    seps = _combine_separations(rings, how, [per_frame[i][3] for i in use])
    films = [frames[i].film for i in use if frames[i].film is not None and np.isfinite(frames[i].film.neck_radius)]
    film = films[int(np.argsort([f.neck_radius for f in films])[len(films) // 2])] if films else None
    return CaptureResult(tuple(rings), tuple(seps), tuple(frames), cal, film,
                         any(f.accepted for f in frames))


def _combine_rings(noms, how, per_frame) -> list[RingResult]:
    out = []
    for i, (nom, (kind, _)) in enumerate(zip(noms, how)):
        rfs = [pf[2][i] for pf in per_frame]
        normal = np.asarray(nom.normal, float) / np.linalg.norm(nom.normal)
        if kind == "multi-view":
            c, r, cs, rs = multi_view(rfs, [pf[0] for pf in per_frame], f"ring {i + 1}")
        else:
            vals = np.array([[*f.centre, f.radius] for f in rfs])
            sig = np.array([[*f.centre_sigma, f.radius_sigma] for f in rfs])
            m, e = weighted(vals, sig)
            c, r, cs, rs = m[:3], float(m[3]), e[:3], float(e[3])
        out.append(RingResult(i + 1, tuple(float(v) for v in c), tuple(float(v) for v in normal), float(r), float(rs),
                              tuple(float(v) for v in cs), nom.radius, kind, len(rfs),
                              float(np.median([f.rms_mm for f in rfs]))))
    return out


def _combine_separations(rings: list[RingResult], how, seps: list[np.ndarray]) -> list[Separation]:
    out = []
    for i in range(len(rings) - 1):
        a, b = rings[i], rings[i + 1]
        if "multi-view" in (how[i][0], how[i + 1][0]):
            d = np.subtract(b.centre, a.centre)
            u = d / max(np.linalg.norm(d), 1e-12)
            s = float(np.sqrt(np.sum((u * a.centre_sigma) ** 2) + np.sum((u * b.centre_sigma) ** 2)))
            out.append(Separation((a.index, b.index), float(np.linalg.norm(d)), s))
        else:
            m, e = weighted(np.array([s[i, 0] for s in seps]), np.array([s[i, 1] for s in seps]))
            out.append(Separation((a.index, b.index), float(m[0]), float(e[0])))
    return out


def _fmt(v: float, nd: int) -> str:
    s = f"{v:.{nd}f}"
    return "0." + "0" * nd if s.startswith("-") and float(s) == 0 else s


def rings_toml(result: CaptureResult, frame: str = "board") -> str:
    """``[[topology.rings]]`` TOML tables; ``frame='rig'`` puts the origin at the mean centre, z along the axis."""
    centres = np.array([r.centre for r in result.rings])
    if frame == "rig":
        z = np.mean([r.normal for r in result.rings], axis=0)
        z /= np.linalg.norm(z)
        x = np.array([1.0, 0, 0]) - z * z[0]
        x /= np.linalg.norm(x)
        M = np.stack([x, np.cross(z, x), z])
        centres = (centres - centres.mean(axis=0)) @ M.T
        normals = [M @ np.asarray(r.normal) for r in result.rings]
    elif frame == "board":
        normals = [np.asarray(r.normal) for r in result.rings]
    else:
        raise CaptureError(f"rings_toml: unknown frame {frame!r} (expected 'board' or 'rig')")
    lines = [f"# measured from {len(result.frames)} photo(s); {frame} frame, millimetres"
             + ("" if result.ok else "; WARNING: every photo was flagged, check the overlays")]
    for r, c, n in zip(result.rings, centres, normals):
        lines += ["", "[[topology.rings]]",
                  f"# ring {r.index}: radius {r.radius:.3f} +/- {r.radius_sigma:.3f} mm (nominal {r.nominal_radius:g}), "
                  f"{r.method}, {r.photos_used} photo(s)",
                  f"centre = [{', '.join(_fmt(v, 2) for v in c)}]",
                  f"normal = [{', '.join(_fmt(v, 6) for v in n)}]",
                  f"radius = {_fmt(r.radius, 2)}"]
    for s in result.separations:
        lines.append(f"# separation ring {s.rings[0]}-{s.rings[1]}: {s.distance:.3f} +/- {s.sigma:.3f} mm")
    return "\n".join(lines) + "\n"
