"""Bad input: huge, truncated, unreadable files; no board; no rings; wrong board definition."""

from __future__ import annotations

import struct
import tracemalloc
import zlib
from dataclasses import replace

import cv2
import numpy as np
import pytest

from occa_build.capture import BoardSpec, CaptureError, capture, image_size, load_image
from occa_build.capture.synth import Scene, encode, render

from capture_photos import nominal, photo, true_calibration


def _chunk(tag: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))


def huge_png(w: int = 20000, h: int = 20000) -> bytes:
    """A tiny file whose header claims w x h pixels (the IDAT would inflate to 1.2 GB)."""
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(b"\0" * 1000)) + _chunk(b"IEND", b"")


def one_line(exc: pytest.ExceptionInfo, *words: str) -> None:
    msg = str(exc.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_huge_png_refused_before_decoding(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*a, **k):
        raise AssertionError("decoder must not run")
    monkeypatch.setattr(cv2, "imdecode", boom)
    tracemalloc.start()
    with pytest.raises(CaptureError) as exc:
        load_image(huge_png(), max_pixels=50_000_000, name="huge.png")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    one_line(exc, "huge.png", "20000x20000")
    assert peak < 5_000_000


def test_huge_jpeg_header_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    data = bytearray(encode(np.zeros((16, 16, 3), np.uint8), 90))
    i = data.index(b"\xff\xc0")
    data[i + 5:i + 9] = struct.pack(">HH", 20000, 20000)
    monkeypatch.setattr(cv2, "imdecode", lambda *a, **k: pytest.fail("decoded"))
    assert image_size(bytes(data)) == (20000, 20000)
    with pytest.raises(CaptureError) as exc:
        capture([("big.jpg", bytes(data))], BoardSpec(), nominal(photo("clean", 11)[1]))
    one_line(exc, "big.jpg", "limit")


@pytest.mark.parametrize("kind", ["png", "jpg"])
def test_truncated_files(kind: str) -> None:
    data = encode(np.full((64, 64, 3), 128, np.uint8), 90 if kind == "jpg" else 0)
    with pytest.raises(CaptureError) as exc:
        load_image(data[: len(data) // 2], name=f"cut.{kind}")
    one_line(exc, f"cut.{kind}", "truncated")


def test_unreadable_files(tmp_path) -> None:
    with pytest.raises(CaptureError) as exc:
        load_image(b"GIF89a not an image", name="x.gif")
    one_line(exc, "x.gif", "not a PNG or JPEG")
    with pytest.raises(CaptureError) as exc:
        load_image(tmp_path / "missing.jpg")
    one_line(exc, "missing.jpg", "cannot read")
    bad = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", 8, 8, 8, 2, 0, 0, 0)) + _chunk(b"IDAT", b"junk") + _chunk(b"IEND", b"")
    with pytest.raises(CaptureError) as exc:
        load_image(bad, name="junk.png")
    one_line(exc, "junk.png", "decoded")


def test_no_board() -> None:
    img = np.full((600, 800, 3), 170, np.uint8)
    gt = photo("clean", 11)[1]
    with pytest.raises(CaptureError) as exc:
        capture([("table.png", encode(img))], BoardSpec(), nominal(gt))
    one_line(exc, "table.png", "no ChArUco board")


def test_no_rings() -> None:
    img, gt = render(replace(Scene(), rings=(), seed=5))
    ref = photo("clean", 11)[1]
    with pytest.raises(CaptureError) as exc:
        capture([("empty.png", encode(img))], BoardSpec(), nominal(ref), true_calibration(gt))
    one_line(exc, "empty.png", "ring 1", "not found", "pixel")


@pytest.mark.parametrize("spec,words", [
    (BoardSpec(dictionary="DICT_4X4_50"), ["DICT_5X5_100", "declared as DICT_4X4_50"]),
    (BoardSpec(squares_x=5, squares_y=4), ["not on the declared 5x4 board"]),
])
def test_wrong_board_definition(spec: BoardSpec, words: list[str]) -> None:
    data, gt = photo("clean", 11)
    with pytest.raises(CaptureError) as exc:
        capture([("wrong.png", data)], spec, nominal(gt), true_calibration(gt))
    one_line(exc, "wrong.png", *words)


def test_invalid_board_spec_and_calibration_size() -> None:
    data, gt = photo("clean", 11)
    with pytest.raises(CaptureError):
        capture([("a.png", data)], BoardSpec(marker_mm=40.0), nominal(gt))
    cal = replace(true_calibration(gt), image_size=(800, 600))
    with pytest.raises(CaptureError) as exc:
        capture([("a.png", data)], BoardSpec(), nominal(gt), cal)
    one_line(exc, "a.png", "calibration")


def test_height_unobservable_from_one_photo() -> None:
    data, gt = photo("clean", 11)
    noms = [replace(n, plane_known=False) for n in nominal(gt)]
    with pytest.raises(CaptureError) as exc:
        capture([("a.png", data)], BoardSpec(), noms, true_calibration(gt))
    one_line(exc, "ring 1", "one photo")
