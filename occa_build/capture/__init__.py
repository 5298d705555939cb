"""Photo capture of boundary rings: ChArUco board pose, model-guided ellipse fitting, rings in millimetres."""

from .board import BoardSpec, board_pdf, board_png, make_board
from .calibrate import Calibration, Pose, board_pose, calibrate, load_calibration
from .pipeline import CaptureResult, FrameResult, RingResult, Separation, capture, rings_toml
from .errors import CaptureError
from .film import FilmResult
from .imageio import DEFAULT_MAX_PIXELS, image_size, load_image
from .rings import NominalRing

__all__ = [
    "BoardSpec", "Calibration", "CaptureError", "CaptureResult", "DEFAULT_MAX_PIXELS", "FilmResult", "FrameResult",
    "NominalRing", "Pose", "RingResult", "Separation", "board_pdf", "board_png", "board_pose", "calibrate", "capture",
    "image_size", "load_calibration", "load_image", "make_board", "rings_toml",
]
