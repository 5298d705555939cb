"""Deterministic pictures of a relaxation: convergence SVG and per-vertex displacement colours."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def convergence_svg(residuals: Sequence[float], tol: float | None = None, width: int = 480,
                    height: int = 240) -> bytes:
    """Hand-written SVG of log10(residual) per iteration (and the tolerance line); same input, same bytes."""
    r = np.maximum(np.asarray(residuals, np.float64), 1e-300)
    pad = 40
    logs = np.log10(r) if r.size else np.zeros(1)
    lo = float(np.floor(min(logs.min(), np.log10(tol) if tol else logs.min())))
    hi = float(np.ceil(max(logs.max(), lo + 1)))
    n = max(len(r) - 1, 1)
    xs = pad + (width - 2 * pad) * np.arange(len(r)) / n
    ys = height - pad - (height - 2 * pad) * (logs[: len(r)] - lo) / (hi - lo)
    pts = " ".join(f"{x:.2f},{y:.2f}" for x, y in zip(xs, ys))
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}">',
        f'<rect x="0" y="0" width="{width}" height="{height}" fill="white"/>',
        f'<line x1="{pad}" y1="{height - pad}" x2="{width - pad}" y2="{height - pad}" stroke="black"/>',
        f'<line x1="{pad}" y1="{pad}" x2="{pad}" y2="{height - pad}" stroke="black"/>',
        f'<text x="{pad - 4}" y="{pad + 4}" font-size="10" text-anchor="end">1e{int(hi)}</text>',
        f'<text x="{pad - 4}" y="{height - pad + 4}" font-size="10" text-anchor="end">1e{int(lo)}</text>',
        f'<text x="{width - pad}" y="{height - pad + 14}" font-size="10" text-anchor="end">'
        f"iteration {len(r) - 1}</text>",
        f'<text x="{width / 2:.0f}" y="14" font-size="11" text-anchor="middle">max |H| L per iteration</text>',
    ]
    if tol:
        yt = height - pad - (height - 2 * pad) * (np.log10(tol) - lo) / (hi - lo)
        parts.append(
            f'<line x1="{pad}" y1="{yt:.2f}" x2="{width - pad}" y2="{yt:.2f}" stroke="grey" stroke-dasharray="4 3"/>'
        )
    parts.append(f'<polyline fill="none" stroke="#c0392b" stroke-width="1.5" points="{pts}"/>')
    parts.append("</svg>")
    return ("\n".join(parts) + "\n").encode("ascii")


def displacement_colors(displacement: np.ndarray, fixed: np.ndarray | None = None) -> np.ndarray:
    """RGBA uint8 per vertex like the paper's Figure 2d: yellow (mild) to red (most moved), fixed green."""
    d = np.asarray(displacement, np.float64)
    top = float(d.max(initial=0.0))
    s = d / top if top > 0 else np.zeros_like(d)
    rgba = np.empty((len(d), 4), np.uint8)
    rgba[:, 0] = 255
    rgba[:, 1] = np.round(230.0 * (1.0 - s)).astype(np.uint8)
    rgba[:, 2] = 0
    rgba[:, 3] = 255
    if fixed is not None:
        rgba[np.asarray(fixed, bool)] = (40, 160, 70, 255)
    return rgba
