"""Intensity profiles across the wire and the sub-pixel centre of the dark band on each."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from occa_build.opencv import cv2

MIN_CONTRAST = 12.0


def sample(gray: np.ndarray, pts: np.ndarray, normals: np.ndarray, half: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear profiles (N, M) along normals through pts, and the offsets (M,) in px."""
    off = np.arange(-half, half + step / 2, step)
    grid = pts[:, None, :] + off[None, :, None] * normals[:, None, :]
    prof = cv2.remap(gray, grid[..., 0].astype(np.float32), grid[..., 1].astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0)
    return prof, off


def darkest(prof: np.ndarray, off: np.ndarray, wire_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Coarse wire position: minimum of the profile smoothed to the wire width; valid where contrast suffices."""
    step = off[1] - off[0]
    sm = gaussian_filter1d(prof, max(wire_px / 2 / step, 1.0), axis=1, mode="nearest")
    j = np.argmin(sm, axis=1)
    lo = sm[np.arange(len(sm)), j]
    bg = np.median(sm, axis=1)
    valid = (bg - lo > MIN_CONTRAST) & (prof.min(axis=1) >= 0)
    return off[j], valid


def band_centre(prof: np.ndarray, off: np.ndarray, wire_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint of the outermost half-level crossings of the dark band, each side's level from its own background."""
    step = off[1] - off[0]
    n, m = prof.shape
    P = gaussian_filter1d(prof, 0.8, axis=1, mode="nearest")
    e = 8
    bg_l, bg_r = np.median(P[:, :e], axis=1), np.median(P[:, -e:], axis=1)
    core = slice(e, m - e)
    jmin = np.argmin(P[:, core], axis=1) + e
    rows = np.arange(n)
    vmin = P[rows, jmin]
    lev_l, lev_r = (bg_l + vmin) / 2, (bg_r + vmin) / 2
    W = int(np.ceil((1.5 * wire_px + 3) / step))
    j = np.arange(m)[None]
    win_lo, win_hi = np.maximum(jmin - W, 1), np.minimum(jmin + W, m - 2)
    below_l = (P < lev_l[:, None]) & (j >= win_lo[:, None]) & (j <= jmin[:, None])
    below_r = (P < lev_r[:, None]) & (j <= win_hi[:, None]) & (j >= jmin[:, None])
    jl = np.argmax(below_l, axis=1)
    jr = m - 1 - np.argmax(below_r[:, ::-1], axis=1)
    pl0, pl1 = P[rows, jl - 1], P[rows, jl]
    pr0, pr1 = P[rows, jr], P[rows, np.minimum(jr + 1, m - 1)]
    xl = off[jl - 1] + step * (pl0 - lev_l) / np.where(pl0 - pl1 == 0, 1e-9, pl0 - pl1)
    xr = off[jr] + step * (pr0 - lev_r) / np.where(pr0 - pr1 == 0, 1e-9, pr0 - pr1)
    width = xr - xl
    contrast = np.minimum(bg_l, bg_r) - vmin
    valid = ((contrast > MIN_CONTRAST) & (jl > win_lo) & (jr < win_hi) & (pl0 >= lev_l) & (pr1 >= lev_r)
             & (width > 0.4 * wire_px) & (width < 2.5 * wire_px + 2) & (prof.min(axis=1) >= 0))
    return (xl + xr) / 2, width, valid

