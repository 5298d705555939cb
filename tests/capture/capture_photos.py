"""Shared helpers: fresh synthetic photos (cached per session) and the truth they were rendered from."""

from __future__ import annotations

import functools

import numpy as np
from occa_build.capture import Calibration, NominalRing
from occa_build.capture.synth import encode, render, scene_for


@functools.lru_cache(maxsize=64)
def photo(condition: str, seed: int) -> tuple[bytes, dict]:
    """PNG bytes (lossless wrapper; JPEG artefacts are already inside the conditions) and ground truth."""
    img, gt = render(scene_for(condition, seed))
    return encode(img), gt


def true_calibration(gt: dict) -> Calibration:
    """The renderer's exact camera, as a saved calibration would give it."""
    return Calibration(np.array(gt["K"]), np.array(gt["dist"]), 0.0, tuple(gt["image_size"]), "truth")


def nominal(gt: dict, radius_error: float = 0.03, offset: tuple = (2.5, -2.0, 4.0)) -> list[NominalRing]:
    """Design-intent rings deliberately off the truth: radius +3 %, centre a few mm off, upper height unknown."""
    lo, hi = gt["rings"]
    return [NominalRing(lo["radius"] * (1 + radius_error), tuple(np.add(lo["centre"], (*offset[:2], 0.0))),
                        plane_known=True),
            NominalRing(hi["radius"] * (1 + radius_error), tuple(np.add(hi["centre"], offset)))]

