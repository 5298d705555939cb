"""ChArUco board definition and printable board files at true scale.

Board frame used throughout the capture stage: origin at the bottom-left corner of the
chessboard area as printed (label text below it), x along ``squares_x``, y along ``squares_y``,
z up out of the table, millimetres. OpenCV's own board frame (origin top-left, y down the
print, z into the table) maps to it by ``(x, H - y, -z)`` with ``H = squares_y * square_mm``.
"""

from __future__ import annotations

import functools
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from occa_build.opencv import cv2
from .errors import CaptureError

MM_PER_INCH = 25.4
PT_PER_MM = 72.0 / MM_PER_INCH


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board as printed: squares, measured square and marker sizes (mm), dictionary name."""

    squares_x: int = 7
    squares_y: int = 5
    square_mm: float = 36.0
    marker_mm: float = 27.0
    dictionary: str = "DICT_5X5_100"
    legacy_pattern: bool = False

    @property
    def width_mm(self) -> float:
        """Chessboard width along x."""
        return self.squares_x * self.square_mm

    @property
    def height_mm(self) -> float:
        """Chessboard height along y."""
        return self.squares_y * self.square_mm

    @property
    def n_markers(self) -> int:
        """Number of ArUco markers on the board."""
        return self.squares_x * self.squares_y // 2

    def label(self) -> str:
        """Human-readable one-line description printed on the board."""
        return (f"ChArUco {self.squares_x}x{self.squares_y} {self.dictionary} square {self.square_mm:g} mm "
                f"marker {self.marker_mm:g} mm{' legacy' if self.legacy_pattern else ''}")


def dictionary(name: str) -> cv2.aruco.Dictionary:
    """Predefined ArUco dictionary by its OpenCV name, e.g. ``DICT_5X5_100``."""
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise CaptureError(f"board: unknown ArUco dictionary {name!r} (expected e.g. 'DICT_5X5_100')")
    return cv2.aruco.getPredefinedDictionary(code)


def validate(spec: BoardSpec) -> None:
    """Raise CaptureError if the board definition cannot exist."""
    if spec.squares_x < 2 or spec.squares_y < 2:
        raise CaptureError(f"board: need at least 2x2 squares, got {spec.squares_x}x{spec.squares_y}")
    if not 0 < spec.marker_mm < spec.square_mm:
        raise CaptureError(f"board: marker_mm {spec.marker_mm} must be between 0 and square_mm {spec.square_mm}")
    size = dictionary(spec.dictionary).bytesList.shape[0]
    if spec.n_markers > size:
        raise CaptureError(f"board: {spec.n_markers} markers needed but {spec.dictionary} has only {size}")


@functools.lru_cache(maxsize=32)
def make_board(spec: BoardSpec) -> cv2.aruco.CharucoBoard:
    """The OpenCV CharucoBoard for a spec (cached; treat as read-only)."""
    validate(spec)
    board = cv2.aruco.CharucoBoard((spec.squares_x, spec.squares_y), float(spec.square_mm),
                                   float(spec.marker_mm), dictionary(spec.dictionary))
    board.setLegacyPattern(spec.legacy_pattern)
    return board


def cv_to_board(points: np.ndarray, spec: BoardSpec) -> np.ndarray:
    """OpenCV board coordinates -> board frame (z up); the map is its own inverse."""
    p = np.asarray(points, float).reshape(-1, 3)
    return np.stack([p[:, 0], spec.height_mm - p[:, 1], -p[:, 2]], axis=1)


BOARD_TO_CV_R = np.diag([1.0, -1.0, -1.0])


def board_to_cv_t(spec: BoardSpec) -> np.ndarray:
    """Translation of the board-frame -> OpenCV-board-frame map."""
    return np.array([0.0, spec.height_mm, 0.0])


def exact_px_per_mm(spec: BoardSpec, px_per_mm: float) -> float:
    """Resolution adjusted so that one square is a whole number of pixels."""
    return max(int(round(spec.square_mm * px_per_mm)), 8) / spec.square_mm


def board_bitmap(spec: BoardSpec, px_per_mm: float, margin_mm: float = 10.0, label_mm: float = 8.0) -> np.ndarray:
    """Grey board image with a white quiet zone and a text label strip below; squares are whole pixels."""
    board = make_board(spec)
    sq_px = max(int(round(spec.square_mm * px_per_mm)), 8)
    margin = int(round(margin_mm * px_per_mm))
    img = board.generateImage((spec.squares_x * sq_px + 2 * margin, spec.squares_y * sq_px + 2 * margin), marginSize=margin)
    strip = np.full((int(round(label_mm * px_per_mm)), img.shape[1]), 255, np.uint8)
    scale = max(strip.shape[0] / 40.0, 0.3)
    text = f"{spec.label()}  -  check: one square = {spec.square_mm:g} mm"
    cv2.putText(strip, text, (margin, int(strip.shape[0] * 0.7)), cv2.FONT_HERSHEY_SIMPLEX, scale, 0,
                max(1, int(round(scale * 1.5))), cv2.LINE_AA)
    return np.vstack([img, strip])


def _png_chunk(tag: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)


def board_png(spec: BoardSpec, dpi: float = 300.0) -> bytes:
    """PNG of the board at ``dpi`` with a pHYs chunk so that it prints at true scale."""
    ppmm = exact_px_per_mm(spec, dpi / MM_PER_INCH)
    img = board_bitmap(spec, ppmm)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise CaptureError("board: PNG encoding failed")
    data = buf.tobytes()
    ppm = int(round(ppmm * 1000))
    phys = _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))
    return data[:33] + phys + data[33:]


def _pdf(objects: list[bytes]) -> bytes:
    """Serialise numbered PDF objects (1..n, object 1 the catalog) with a cross-reference table."""
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += b"%d 0 obj\n" % i + body + b"\nendobj\n"
    xref = len(out)
    out += b"xref\n0 %d\n0000000000 65535 f \n" % (len(objects) + 1)
    out += b"".join(b"%010d 00000 n \n" % o for o in offsets)
    out += b"trailer\n<< /Size %d /Root 1 0 R >>\nstartxref\n%d\n%%%%EOF\n" % (len(objects) + 1, xref)
    return bytes(out)


def board_pdf(spec: BoardSpec, dpi: float = 300.0) -> bytes:
    """One-page PDF (A4, A3 or custom) with the board image placed at true scale; deterministic bytes."""
    ppmm = exact_px_per_mm(spec, dpi / MM_PER_INCH)
    img = board_bitmap(spec, ppmm)
    h_px, w_px = img.shape
    w_mm, h_mm = w_px / ppmm, h_px / ppmm
    page = next(((pw, ph) for pw, ph in ((210.0, 297.0), (297.0, 210.0), (297.0, 420.0), (420.0, 297.0))
                 if pw >= w_mm + 20 and ph >= h_mm + 20), (w_mm + 20, h_mm + 20))
    pw, ph = page[0] * PT_PER_MM, page[1] * PT_PER_MM
    iw, ih = w_mm * PT_PER_MM, h_mm * PT_PER_MM
    x0, y0 = (pw - iw) / 2, (ph - ih) / 2
    content = (b"q %.4f 0 0 %.4f %.4f %.4f cm /Im0 Do Q\n" % (iw, ih, x0, y0)
               + b"BT /F1 9 Tf %.2f %.2f Td (Print at 100%% scale, no fitting. Measure one square: it must be %s mm.) Tj ET\n"
               % (x0, max(y0 - 14, 10.0), (b"%g" % spec.square_mm)))
    pixels = zlib.compress(img.tobytes(), 9)
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        b"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 %.4f %.4f] /Resources << /XObject << /Im0 4 0 R >> "
        b"/Font << /F1 6 0 R >> >> /Contents 5 0 R >>" % (pw, ph),
        b"<< /Type /XObject /Subtype /Image /Width %d /Height %d /ColorSpace /DeviceGray /BitsPerComponent 8 "
        b"/Interpolate false /Filter /FlateDecode /Length %d >>\nstream\n" % (w_px, h_px, len(pixels)) + pixels + b"\nendstream",
        b"<< /Length %d >>\nstream\n" % len(content) + content + b"endstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>",
    ]
    return _pdf(objects)
