"""Synthetic strip parts for nesting and cut-file tests: curved bands with rivet holes and a tag."""

from __future__ import annotations

import numpy as np

from occa_build.fabrication.parts import Part


def band(length: float, width: float, radius: float = np.inf, taper: float = 0.0, n: int | None = None) -> np.ndarray:
    """CCW outline of a band whose centreline is an arc (radius > 0 bends left, inf = straight)."""
    n = n or max(8, int(length / 15) + 1)
    s = np.linspace(-0.5 * length, 0.5 * length, n)
    half = 0.5 * width * (1.0 + taper * (s / length))
    if np.isinf(radius):
        centre = np.c_[s, np.zeros(n)]
        normal = np.tile([0.0, 1.0], (n, 1))
    else:
        a = s / radius
        centre = np.c_[radius * np.sin(a), radius * (1.0 - np.cos(a))]
        normal = np.c_[-np.sin(a), np.cos(a)]
    right = centre - half[:, None] * normal
    left = centre + half[:, None] * normal
    return np.vstack([right, left[::-1]])


def centreline(length: float, radius: float, s: np.ndarray) -> np.ndarray:
    """Points on the band's centreline at arc lengths s (measured from the middle)."""
    if np.isinf(radius):
        return np.c_[s, np.zeros_like(s)]
    a = s / radius
    return np.c_[radius * np.sin(a), radius * (1.0 - np.cos(a))]


def tag_strokes(origin: np.ndarray, height: float = 6.0) -> tuple[np.ndarray, ...]:
    """A short single-stroke mark (a 'W' and a bar) near origin, standing in for an engraved tag."""
    h = height
    w = np.array([[0, h], [0.25 * h, 0], [0.5 * h, 0.6 * h], [0.75 * h, 0], [h, h]]) - [0.5 * h, 0.5 * h]
    bar = np.array([[1.4 * h, -0.5 * h], [1.4 * h, 0.5 * h]]) - [0.5 * h, 0]
    return (w + origin, bar + origin)


def strip_part(pid: str, colour: str, length: float, width: float, radius: float = np.inf,
               taper: float = 0.0, pitch: float = 80.0, hole: float = 4.1, strip: int = -1,
               angle: float = 0.0, offset: tuple[float, float] = (0.0, 0.0)) -> Part:
    """One band part with holes along the centreline every ~pitch mm, posed at an arbitrary angle."""
    outline = band(length, width, radius, taper)
    k = max(2, int(length // pitch))
    s = np.linspace(-0.5 * length + 0.5 * pitch, 0.5 * length - 0.5 * pitch, k)
    holes = centreline(length, radius, s)
    tag_at = centreline(length, radius, np.array([s[0] + 0.5 * pitch]))[0]
    engraving = tag_strokes(tag_at, min(6.0, 0.3 * width))
    c, si = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    rot = np.array([[c, -si], [si, c]])
    move = lambda p: p @ rot.T + np.asarray(offset)  # noqa: E731
    return Part(id=pid, colour=colour, outline=move(outline), holes=move(holes),
                hole_diameter=np.full(k, hole), hole_rivets=np.arange(k, dtype=np.int64),
                engraving=tuple(move(e) for e in engraving), strip=strip)


def occa_like(seed: int = 0, n_inner: int = 84, n_outer: int = 112) -> list[Part]:
    """Occa-like set: near-straight unrolled ring strips (inner) and gently curved open strips (outer)."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(n_inner):
        length = rng.uniform(700, 1500)
        width = rng.uniform(45, 90)
        radius = rng.choice([-1, 1]) * rng.uniform(4000, 20000)
        parts.append(strip_part(f"B-{i + 1:03d}", "inner", length, width, radius, rng.uniform(-0.3, 0.3),
                                strip=i, angle=rng.uniform(0, 360)))
    for i in range(n_outer):
        length = rng.uniform(300, 1500)
        width = rng.uniform(40, 75)
        radius = rng.choice([-1, 1]) * rng.uniform(700, 4000)
        parts.append(strip_part(f"W-{i + 1:03d}", "outer", length, width, radius, rng.uniform(-0.2, 0.2),
                                strip=n_inner + i, angle=rng.uniform(0, 360)))
    return parts


def arc_bands(seed: int = 1, n: int = 196) -> list[Part]:
    """The research note's deliberately curved set: 300-1400 mm arcs, 30-45 mm wide, radius 400-3000 mm."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(n):
        length = rng.uniform(300, 1400)
        radius = rng.uniform(400, 3000)
        radius = max(radius, length / 3.0)
        colour = "inner" if i < n * 3 // 7 else "outer"
        parts.append(strip_part(f"A-{i + 1:03d}", colour, length, rng.uniform(30, 45), radius,
                                pitch=70.0, strip=i))
    return parts


def small_set(seed: int = 2, n: int = 12) -> list[Part]:
    """A handful of mixed parts for quick tests (both colours)."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(n):
        colour = "inner" if i % 3 == 0 else "outer"
        radius = np.inf if i % 4 == 0 else rng.choice([-1, 1]) * rng.uniform(600, 3000)
        parts.append(strip_part(f"{'B' if colour == 'inner' else 'W'}-{i + 1:02d}", colour,
                                rng.uniform(250, 900), rng.uniform(40, 100), radius, rng.uniform(-0.2, 0.2),
                                strip=i, angle=rng.uniform(0, 360), offset=tuple(rng.uniform(-500, 500, 2))))
    return parts


def bent_strips(n: int = 16, colour: str = "outer") -> list[Part]:
    """Uneven V-shaped strips (two straight arms meeting at a mitred bend), like Occa's junction parts."""
    from shapely import LineString

    parts = []
    for i in range(n):
        arms = [(-500 - 20 * (i % 4), 500), (0, 0), (600, 450 + 15 * (i % 3))]
        poly = LineString(arms).buffer((140 + 5 * (i % 2)) / 2, cap_style="flat", join_style="mitre")
        pts = np.asarray(poly.exterior.coords)[:-1]
        if not poly.exterior.is_ccw:
            pts = pts[::-1]
        parts.append(Part(f"V-{i:02d}", colour, pts, np.zeros((0, 2)), np.zeros(0), np.zeros(0, int), ()))
    return parts
