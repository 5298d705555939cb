"""Camera intrinsics and board pose from ChArUco views (OpenCV 5 object API only)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from occa_build.opencv import cv2
from .board import BOARD_TO_CV_R, BoardSpec, board_to_cv_t, dictionary, make_board
from .errors import CaptureError

MIN_CORNERS = 6
MAX_BOARD_RMS_PX = 2.0
_OTHER_DICTS = ("DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_7X7_250", "DICT_ARUCO_ORIGINAL",
                "DICT_APRILTAG_36h11")


@dataclass(frozen=True)
class Calibration:
    """Pinhole intrinsics K (3x3), OpenCV distortion coefficients, RMS reprojection error (px)."""

    K: np.ndarray
    dist: np.ndarray
    rms: float
    image_size: tuple[int, int]
    source: str = "calibrated"

    def to_json(self) -> str:
        """Deterministic JSON text."""
        return json.dumps({"K": np.asarray(self.K).tolist(), "dist": np.asarray(self.dist).ravel().tolist(),
                           "rms": float(self.rms), "image_size": list(self.image_size), "source": self.source},
                          sort_keys=True, indent=1)


def load_calibration(text: str, name: str = "calibration") -> Calibration:
    """Calibration from JSON text written by ``Calibration.to_json``."""
    try:
        d = json.loads(text)
        K = np.asarray(d["K"], float).reshape(3, 3)
        dist = np.asarray(d.get("dist", []), float).ravel()
        size = tuple(int(v) for v in d["image_size"])
    except (ValueError, KeyError, TypeError) as exc:
        raise CaptureError(f"{name}: not a calibration file ({exc.__class__.__name__}: {exc})") from None
    if len(size) != 2 or K[2, 2] != 1 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CaptureError(f"{name}: calibration has an invalid camera matrix or image size")
    return Calibration(K, dist, float(d.get("rms", 0.0)), (size[0], size[1]), str(d.get("source", "file")))


@dataclass(frozen=True)
class BoardView:
    """ChArUco detections in one image: board-frame object points and image points."""

    obj: np.ndarray
    img: np.ndarray
    marker_ids: tuple[int, ...]


@dataclass(frozen=True)
class Pose:
    """Board frame -> camera: X_cam = R @ X_board + t; camera centre and board fit quality."""

    R: np.ndarray
    t: np.ndarray
    rms_px: float
    n_corners: int
    marker_ids: tuple[int, ...] = field(default=())

    @property
    def camera_centre(self) -> np.ndarray:
        """Camera centre in the board frame (mm)."""
        return -self.R.T @ self.t

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues vector of R."""
        return cv2.Rodrigues(self.R)[0].ravel()


def _detector(spec: BoardSpec, calib: Calibration | None) -> cv2.aruco.CharucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    cparams = cv2.aruco.CharucoParameters()
    if calib is not None:
        cparams.cameraMatrix = np.asarray(calib.K, np.float64)
        cparams.distCoeffs = np.asarray(calib.dist, np.float64).reshape(1, -1)
    return cv2.aruco.CharucoDetector(make_board(spec), cparams, params)


def _guess_dictionary(gray: np.ndarray, declared: str) -> str | None:
    """Name of another dictionary whose markers are visible, to explain a wrong board definition."""
    for name in _OTHER_DICTS:
        if name == declared:
            continue
        _, ids, _ = cv2.aruco.ArucoDetector(dictionary(name)).detectMarkers(gray)
        if ids is not None and len(ids) >= 3:
            return name
    return None


def detect_board(gray: np.ndarray, spec: BoardSpec, name: str, calib: Calibration | None = None) -> BoardView:
    """ChArUco corners matched to board-frame points, with one-line errors for each failure mode."""
    ch_c, ch_id, mk_c, mk_id = _detector(spec, calib).detectBoard(gray)
    ids = tuple(sorted(int(i) for i in np.ravel(mk_id))) if mk_id is not None else ()
    if not ids:
        other = _guess_dictionary(gray, spec.dictionary)
        if other:
            raise CaptureError(f"{name}: board markers look like {other}, but the board is declared as {spec.dictionary}")
        raise CaptureError(f"{name}: no ChArUco board found (no {spec.dictionary} markers detected)")
    foreign = [i for i in ids if i >= spec.n_markers]
    if foreign:
        raise CaptureError(f"{name}: marker ids {foreign[:6]} are not on the declared {spec.squares_x}x{spec.squares_y} "
                           f"board (ids 0-{spec.n_markers - 1}); check squares_x/squares_y")
    n = 0 if ch_id is None else len(ch_id)
    if n == 0:
        raise CaptureError(f"{name}: {len(ids)} markers found but no ChArUco corners; check squares_x/squares_y, "
                           f"marker_mm and legacy_pattern")
    if n < MIN_CORNERS:
        raise CaptureError(f"{name}: only {n} ChArUco corners found (need {MIN_CORNERS}); show more of the board")
    obj, img = make_board(spec).matchImagePoints(ch_c, ch_id)
    obj_board = (np.asarray(obj, float).reshape(-1, 3) - board_to_cv_t(spec)) @ BOARD_TO_CV_R
    return BoardView(obj_board, np.asarray(img, float).reshape(-1, 2), ids)


def solve_pose(view: BoardView, calib: Calibration, name: str) -> Pose:
    """Board pose by solvePnP + LM refinement; a large reprojection error means a wrong board definition."""
    obj, img = view.obj.astype(np.float64), view.img.astype(np.float64)
    K, dist = np.asarray(calib.K, np.float64), np.asarray(calib.dist, np.float64).reshape(1, -1)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CaptureError(f"{name}: board pose could not be solved from {len(obj)} corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj = cv2.projectPoints(obj, rvec, tvec, K, dist)[0].reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum((proj - img) ** 2, axis=1))))
    if rms > MAX_BOARD_RMS_PX:
        worst = img[int(np.argmax(np.sum((proj - img) ** 2, axis=1)))]
        raise CaptureError(f"{name}: board corners do not fit the declared board (RMS {rms:.1f} px, worst near pixel "
                           f"({worst[0]:.0f}, {worst[1]:.0f})); check squares, sizes and legacy_pattern")
    R = cv2.Rodrigues(rvec)[0]
    if (R @ np.array([0.0, 0.0, 1.0]))[2] > 0:
        raise CaptureError(f"{name}: board seen from below; check the board definition")
    return Pose(R, tvec.ravel(), rms, len(obj), view.marker_ids)


def board_pose(gray: np.ndarray, spec: BoardSpec, calib: Calibration, name: str = "<image>") -> Pose:
    """Board pose (board frame -> camera) in one photo."""
    return solve_pose(detect_board(gray, spec, name, calib), calib, name)


def _views(images: list[tuple[str, np.ndarray]], spec: BoardSpec) -> tuple[list[BoardView], tuple[int, int]]:
    sizes = {img.shape[1::-1] for _, img in images}
    if len(sizes) != 1:
        raise CaptureError(f"{images[0][0]}: calibration images differ in size {sorted(sizes)}")
    gray = [(n, img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)) for n, img in images]
    return [detect_board(g, spec, n) for n, g in gray], sizes.pop()


def calibrate(images: list[tuple[str, np.ndarray]], spec: BoardSpec) -> Calibration:
    """Intrinsics from several board views (vary tilt and roll); fewer than 3 views fix the principal point."""
    if not images:
        raise CaptureError("calibration: no images given")
    views, size = _views(images, spec)
    obj = [v.obj.astype(np.float32) for v in views]
    img = [v.img.astype(np.float32) for v in views]
    w, h = size
    f0 = 1.2 * max(w, h)
    K0 = np.array([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]])
    if len(views) >= 3:
        flags, dist0 = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3, np.zeros(5)
    else:
        flags, dist0 = _FOCAL_ONLY, np.zeros(5)
    rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, size, K0, dist0, flags=flags)
    return Calibration(np.asarray(K), np.asarray(dist).ravel(), float(rms), size,
                       "calibrated" if len(views) >= 3 else "focal-only")


_FOCAL_ONLY = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
               | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)


def focal_from_views(views: list[BoardView], size: tuple[int, int]) -> Calibration:
    """Focal length only (principal point at the image centre, no distortion) from the measurement photos."""
    w, h = size
    f0 = 1.2 * max(w, h)
    K0 = np.array([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]])
    rms, K, dist, _, _ = cv2.calibrateCamera([v.obj.astype(np.float32) for v in views],
                                             [v.img.astype(np.float32) for v in views], size, K0, np.zeros(5),
                                             flags=_FOCAL_ONLY)
    return Calibration(np.asarray(K), np.zeros(5), float(rms), size, "focal-from-board")
