"""Safe image loading: check format, size and completeness from the header before decoding."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from occa_build.opencv import cv2
from .errors import CaptureError

DEFAULT_MAX_PIXELS = 50_000_000
_PNG_SIG = b"\x89PNG\r\n\x1a\n"
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _png_size(data: bytes, name: str) -> tuple[int, int]:
    """Width and height from the IHDR chunk; require an IEND chunk (not truncated)."""
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise CaptureError(f"{name}: truncated or corrupt PNG header")
    w, h = struct.unpack(">II", data[16:24])
    if data.rfind(b"IEND", 33) < 0:
        raise CaptureError(f"{name}: truncated PNG (no IEND chunk)")
    return w, h


def _jpeg_size(data: bytes, name: str) -> tuple[int, int]:
    """Width and height from the first SOF segment; require an EOI after the scan (not truncated)."""
    pos, size = 2, None
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            raise CaptureError(f"{name}: corrupt JPEG (bad marker at byte {pos})")
        marker = data[pos + 1]
        if marker == 0xFF:
            pos += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):
            pos += 2
            continue
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in _SOF and pos + 9 <= len(data):
            h, w = struct.unpack(">HH", data[pos + 5 : pos + 9])
            size = (w, h)
        if marker == 0xDA:
            if size is None:
                raise CaptureError(f"{name}: corrupt JPEG (scan before frame header)")
            if data.find(b"\xff\xd9", pos + 2 + length) < 0:
                raise CaptureError(f"{name}: truncated JPEG (no end-of-image marker)")
            return size
        pos += 2 + length
    raise CaptureError(f"{name}: truncated JPEG (no image data)")


def image_size(data: bytes, name: str = "<bytes>") -> tuple[int, int]:
    """(width, height) read from a PNG or JPEG header without decoding pixels."""
    if data.startswith(_PNG_SIG):
        w, h = _png_size(data, name)
    elif data.startswith(b"\xff\xd8"):
        w, h = _jpeg_size(data, name)
    else:
        raise CaptureError(f"{name}: not a PNG or JPEG file")
    if w == 0 or h == 0:
        raise CaptureError(f"{name}: image header gives zero size {w}x{h}")
    return w, h


def read_bytes(source: bytes | str | Path) -> tuple[bytes, str]:
    """Bytes and a display name from a path or raw bytes."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source), "<bytes>"
    path = Path(source)
    try:
        return path.read_bytes(), str(path)
    except OSError as exc:
        raise CaptureError(f"{path}: cannot read file ({exc.strerror or exc})") from None


def decode_image(data: bytes, name: str, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """BGR uint8 image, refused before decoding when the header exceeds ``max_pixels``."""
    w, h = image_size(data, name)
    if w * h > max_pixels:
        raise CaptureError(f"{name}: image is {w}x{h} = {w * h:,} pixels, over the limit of {max_pixels:,}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise CaptureError(f"{name}: image data could not be decoded")
    return img


def load_image(source: bytes | str | Path, max_pixels: int = DEFAULT_MAX_PIXELS, name: str | None = None) -> np.ndarray:
    """Load a PNG/JPEG from a path or bytes as BGR uint8, checking size and completeness first."""
    data, default = read_bytes(source)
    return decode_image(data, name or default, max_pixels)
