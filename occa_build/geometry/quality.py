"""Fabrication-facing quality measures of a quad mesh: planarity and strip widths."""

from __future__ import annotations

import numpy as np


def quad_planarity(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Distance between each quad's diagonals divided by their mean length (0 = planar)."""
    p = vertices[faces]
    d1 = p[:, 2] - p[:, 0]
    d2 = p[:, 3] - p[:, 1]
    c = np.cross(d1, d2)
    cn = np.linalg.norm(c, axis=1)
    skew = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], c)) / np.maximum(cn, 1e-300)
    mean_diag = 0.5 * (np.linalg.norm(d1, axis=1) + np.linalg.norm(d2, axis=1))
    return np.where(cn > 0, skew / np.maximum(mean_diag, 1e-300), 0.0)


def strip_width_variation(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, float]:
    """Coefficient of variation (std / mean) of the rung lengths of each strip family.

    Returns ``(inner, outer)``: inner (U, ring) strips cross edges 1/3, so their widths are the
    lengths of edges 1/3; outer (V) strips cross edges 0/2.
    """
    p = vertices[faces]
    length = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2)
    inner = length[:, [1, 3]].reshape(-1)
    outer = length[:, [0, 2]].reshape(-1)
    return float(inner.std() / inner.mean()), float(outer.std() / outer.mean())
