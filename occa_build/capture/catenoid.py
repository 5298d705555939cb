"""Catenoid between two equal coaxial rings: the stable branch of R = c cosh(h / 2c)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq, minimize_scalar


def neck_radius(radius: float, separation: float) -> float | None:
    """Neck radius c of the stable catenoid, or None when the rings are too far apart for a film."""
    h = abs(separation)
    if h == 0:
        return float(radius)
    g = lambda c: c * np.cosh(h / (2 * c)) - radius  # noqa: E731
    c_min = minimize_scalar(lambda c: c * np.cosh(h / (2 * c)), bounds=(h * 1e-3, 10 * h + radius), method="bounded").x
    if g(c_min) > 0:
        return None
    return float(brentq(g, c_min, max(radius, c_min * 1.0000001)))


def profile(c: float, z: np.ndarray, z_mid: float) -> tuple[np.ndarray, np.ndarray]:
    """Radius r(z) and slope dr/dz of the catenoid with neck radius c at height z_mid."""
    u = (np.asarray(z, float) - z_mid) / c
    return c * np.cosh(u), np.sinh(u)
