"""The assembly stage's input: strips and rivets as plain arrays, validated once.

Strip ``i`` is drawn and measured from its ribbon, (Q_i, 4, 3) quads in 3D (mm) along the
strip. Rivet ``r`` joins ``rivet_inner[r]`` (an inner strip) to ``rivet_outer[r]`` (an outer
strip) at ``rivet_centres[r]``. Hole numbers, when given, are the 1-based numbers engraved
next to the holes on each strip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occa_build.errors import UserError

COLOURS = ("inner", "outer")


class KitError(UserError):
    """The strips and rivets handed to assembly are inconsistent."""


@dataclass(frozen=True)
class BomRow:
    """One cut part in the bill of materials; ``strip`` links it to its strip (and group)."""

    part: str
    strip: int
    colour: str
    length: float
    holes: int
    sheet: str = ""


@dataclass(frozen=True)
class Kit:
    """Every strip and rivet of an installation, as arrays (see module docstring)."""

    tags: tuple[str, ...]
    colours: tuple[str, ...]
    mass: np.ndarray
    length: np.ndarray
    ribbons: tuple[np.ndarray, ...]
    rivet_centres: np.ndarray
    rivet_inner: np.ndarray
    rivet_outer: np.ndarray
    inner_hole: np.ndarray | None = None
    outer_hole: np.ndarray | None = None

    def __post_init__(self) -> None:
        fields = {
            "tags": tuple(str(t) for t in self.tags),
            "colours": tuple(str(c) for c in self.colours),
            "mass": np.asarray(self.mass, np.float64).reshape(-1),
            "length": np.asarray(self.length, np.float64).reshape(-1),
            "ribbons": tuple(np.asarray(r, np.float64).reshape(-1, 4, 3) for r in self.ribbons),
            "rivet_centres": np.asarray(self.rivet_centres, np.float64).reshape(-1, 3),
            "rivet_inner": np.asarray(self.rivet_inner, np.int64).reshape(-1),
            "rivet_outer": np.asarray(self.rivet_outer, np.int64).reshape(-1),
        }
        for k in ("inner_hole", "outer_hole"):
            if getattr(self, k) is not None:
                fields[k] = np.asarray(getattr(self, k), np.int64).reshape(-1)
        for k, v in fields.items():
            object.__setattr__(self, k, v)
        _validate(self, len(self.tags))

    @property
    def n_strips(self) -> int:
        return len(self.tags)

    @property
    def n_rivets(self) -> int:
        return len(self.rivet_centres)

    @property
    def is_inner(self) -> np.ndarray:
        return np.array([c == "inner" for c in self.colours], bool)

    @property
    def holes(self) -> np.ndarray:
        """Rivet holes per strip."""
        n = self.n_strips
        return np.bincount(self.rivet_inner, minlength=n) + np.bincount(self.rivet_outer, minlength=n)

    def points(self, strip: int) -> np.ndarray:
        """Ribbon corners of one strip, (4 Q, 3)."""
        return self.ribbons[strip].reshape(-1, 3)

    def centroids(self) -> np.ndarray:
        """Mean ribbon corner of every strip, (S, 3)."""
        return np.stack([r.reshape(-1, 3).mean(axis=0) for r in self.ribbons])


def _validate(kit: Kit, n: int) -> None:
    """Raise KitError naming the first inconsistency."""
    if n == 0:
        raise KitError("the kit has no strips")
    if len(set(kit.tags)) != n:
        dup = next(t for t in kit.tags if kit.tags.count(t) > 1)
        raise KitError(f"strip tag {dup!r} is used twice")
    sizes = {"colours": len(kit.colours), "mass": len(kit.mass), "length": len(kit.length),
             "ribbons": len(kit.ribbons)}
    bad = [k for k, v in sizes.items() if v != n]
    if bad:
        raise KitError(f"{bad[0]} has {sizes[bad[0]]} entries for {n} strips")
    wrong = [c for c in kit.colours if c not in COLOURS]
    if wrong:
        raise KitError(f"strip colour {wrong[0]!r} is not 'inner' or 'outer'")
    if not np.all(np.isfinite(kit.mass)) or np.any(kit.mass <= 0):
        raise KitError("every strip needs a positive, finite mass")
    if any(len(r) == 0 for r in kit.ribbons):
        raise KitError("every strip needs at least one ribbon quad to draw and measure")
    r = len(kit.rivet_centres)
    if len(kit.rivet_inner) != r or len(kit.rivet_outer) != r:
        raise KitError("rivet_centres, rivet_inner and rivet_outer must have one entry per rivet")
    for k in ("inner_hole", "outer_hole"):
        h = getattr(kit, k)
        if h is not None and len(h) != r:
            raise KitError(f"{k} must have one entry per rivet")
    if r:
        idx = np.concatenate([kit.rivet_inner, kit.rivet_outer])
        if idx.min() < 0 or idx.max() >= n:
            raise KitError("a rivet names a strip index out of range")
        inner = kit.is_inner
        ok = inner[kit.rivet_inner] & ~inner[kit.rivet_outer]
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise KitError(f"rivet {i} must join an inner strip to an outer strip, got "
                           f"{kit.tags[kit.rivet_inner[i]]} and {kit.tags[kit.rivet_outer[i]]}")


def ribbon_quads(vertices: np.ndarray, faces: np.ndarray, strip_faces: np.ndarray, crossing: int,
                 width: float = 1.0) -> np.ndarray:
    """The quads of a strip crossing edges ``crossing``/``crossing + 2``, narrowed to ``width``.

    Each quad is the bilinear patch of its face with the strip's side edges pulled in, so two
    perpendicular families drawn at ``width < 1`` show as a weave.
    """
    c = vertices[faces[strip_faces]]
    a = 0.5 * (1.0 - width)
    lo, hi = a, 1.0 - a
    if crossing % 2 == 1:
        st = np.array([[0.0, lo], [1.0, lo], [1.0, hi], [0.0, hi]])
    else:
        st = np.array([[lo, 0.0], [hi, 0.0], [hi, 1.0], [lo, 1.0]])
    s, t = st[:, 0], st[:, 1]
    w = np.stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t], axis=1)
    return np.einsum("kc,qcd->qkd", w, c)


def quad_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area of each quad as half the norm of the cross product of its diagonals."""
    p = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]), axis=1)


def kit_from_quadmesh(vertices: np.ndarray, faces: np.ndarray, inner: list[np.ndarray],
                      outer: list[np.ndarray], inner_crossing: int, thickness: float = 3.0,
                      density: float = 1400.0, prefixes: tuple[str, str] = ("B", "W")) -> Kit:
    """A kit straight from a quad mesh: one rivet per quad centre, mass = area x t x density.

    ``inner``/``outer`` are each strip's face indices in order; every face must lie on exactly
    one strip of each. Useful for previews and tests before the fabrication stage has run.
    """
    strips = list(inner) + list(outer)
    ni = len(inner)
    crossing = [inner_crossing] * ni + [1 - inner_crossing] * len(outer)
    areas = quad_areas(vertices, faces)
    mass = np.array([areas[f].sum() for f in strips]) * thickness * density * 1e-9
    length = np.array([_strip_length(vertices, faces, f, c) for f, c in zip(strips, crossing)])
    nf = len(faces)
    strip_of = np.full((nf, 2), -1, np.int64)
    pos = np.zeros((nf, 2), np.int64)
    for s, f in enumerate(strips):
        col = 0 if s < ni else 1
        strip_of[f, col] = s
        pos[f, col] = np.arange(1, len(f) + 1)
    if (strip_of < 0).any():
        raise KitError(f"face {int(np.flatnonzero((strip_of < 0).any(axis=1))[0])} is not on a strip of each colour")
    ribbons = tuple(ribbon_quads(vertices, faces, f, c, 0.72) for f, c in zip(strips, crossing))
    tags = tuple(f"{prefixes[0]}-{k + 1:02d}" for k in range(ni)) + tuple(
        f"{prefixes[1]}-{k + 1:03d}" for k in range(len(outer)))
    return Kit(tags, ("inner",) * ni + ("outer",) * len(outer), mass, length, ribbons,
               vertices[faces].mean(axis=1), strip_of[:, 0], strip_of[:, 1], pos[:, 0], pos[:, 1])


def _strip_length(vertices: np.ndarray, faces: np.ndarray, strip_faces: np.ndarray, crossing: int) -> float:
    """Centreline length: through the midpoints of the crossed edges, face by face."""
    c = vertices[faces[strip_faces]]
    a = 0.5 * (c[:, crossing] + c[:, (crossing + 1) % 4])
    b = 0.5 * (c[:, (crossing + 2) % 4] + c[:, (crossing + 3) % 4])
    return float(np.linalg.norm(b - a, axis=1).sum())
