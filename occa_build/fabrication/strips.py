"""Quad strips (Stripper): walk across opposite edges, two families, inner rings vs outer strips.

A strip of family 0 crosses edges 0/2 of every face it visits, family 1 crosses edges 1/3. It
continues into the neighbour across an edge only when that edge has the same parity there;
otherwise the labelling clashes (always the case around an odd-valence vertex) and the strip
breaks. Each strip is a chain of rungs ``(left[k], right[k])``; quad ``k`` is
``left[k], right[k], right[k+1], left[k+1]``, counter-clockwise seen from outside.
Strips are oriented (end ``a`` = rung 0) and ordered deterministically from the geometry:
inner strips first, then outer, each by centroid height then angle about the mesh centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occa_build.errors import UserError
from occa_build.geometry import quadmesh
from occa_build.geometry.quadmesh import boundary_vertices, valence

INNER_CHOICES = ("rings", "edges-0-2", "edges-1-3")
FAMILY_NAMES = ("edges-0-2", "edges-1-3")


class StripError(UserError):
    """Strips cannot be extracted consistently (odd-valence vertices, clashing face labels)."""

    def __init__(self, message: str, singular: tuple = (), breaks: tuple = ()) -> None:
        super().__init__(message)
        self.singular = singular
        self.breaks = breaks


@dataclass(frozen=True)
class Strip:
    """One strip: ordered faces, the edge each is left through, and its two rails."""

    family: int
    colour: str
    faces: np.ndarray
    exits: np.ndarray
    left: np.ndarray
    right: np.ndarray
    closed: bool
    ends: tuple[str, str]

    @property
    def n_quads(self) -> int:
        return len(self.faces)


@dataclass(frozen=True)
class SingularVertex:
    """An interior vertex with an odd number of faces, and the strips its clash seam breaks."""

    vertex: int
    valence: int
    position: tuple[float, float, float]
    strips: tuple[int, ...]


@dataclass(frozen=True)
class Break:
    """An edge whose two faces label it with different parities: one strip of each family ends."""

    edge: tuple[int, int]
    faces: tuple[int, int]
    strips: tuple[int, int]


@dataclass(frozen=True)
class StripSet:
    """All strips; ``face_strip[f] = (inner, outer)`` strip index, ``face_position`` the index along each."""

    strips: tuple[Strip, ...]
    inner_family: int
    face_strip: np.ndarray
    face_position: np.ndarray
    singular: tuple[SingularVertex, ...]
    breaks: tuple[Break, ...]

    @property
    def n_inner(self) -> int:
        return sum(s.colour == "inner" for s in self.strips)

    def number(self, index: int) -> int:
        """1-based number of a strip within its colour (the number in its tag)."""
        s = self.strips[index]
        return index + 1 if s.colour == "inner" else index - self.n_inner + 1

    def label(self, index: int) -> str:
        return f"{self.strips[index].colour} strip {self.number(index)}"


def twin_half_edges(faces: np.ndarray) -> np.ndarray:
    """(4F,) opposite half-edge of every half-edge, -1 on the boundary; StripError if non-manifold."""
    try:
        return quadmesh.twin_half_edges(faces)
    except ValueError as exc:
        raise StripError(f"{exc}: strips need a manifold quad mesh") from None


Walk = tuple[np.ndarray, np.ndarray, bool, tuple[str, str]]


def _walk_family(faces: np.ndarray, twin: np.ndarray, fam: int) -> list[Walk]:
    """Face/exit sequences of every strip of one family: open ones from their ends, then cycles."""
    nf = len(faces)
    h = np.arange(4 * nf)
    t = twin
    clash = (t >= 0) & ((t % 4) % 2 != h % 4 % 2)
    nxt = np.where((t >= 0) & ~clash, 4 * (t // 4) + (t % 4 + 2) % 4, -1)
    kind = np.where(t < 0, "boundary", "break")
    visited = np.zeros(nf, bool)
    out = []

    def walk(start_exit: int, stop_at: int) -> tuple[list[int], list[int]]:
        fs, xs = [], []
        cur = start_exit
        while True:
            f = cur // 4
            visited[f] = True
            fs.append(f)
            xs.append(cur % 4)
            cur = int(nxt[cur])
            if cur < 0 or cur == stop_at:
                return fs, xs

    ports = h[(h % 4) % 2 == fam]
    for p in ports[nxt[ports] < 0]:
        f = int(p // 4)
        if visited[f]:
            continue
        exit_he = 4 * f + (int(p % 4) + 2) % 4
        fs, xs = walk(exit_he, -2)
        end_b = str(kind[4 * fs[-1] + xs[-1]])
        out.append((np.array(fs), np.array(xs), False, (str(kind[p]), end_b)))
    for f in np.flatnonzero(~visited):
        if visited[f]:
            continue
        start = 4 * int(f) + fam
        fs, xs = walk(start, start)
        out.append((np.array(fs), np.array(xs), True, ("closed", "closed")))
    return out


def _rails(faces: np.ndarray, fs: np.ndarray, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right rail vertices (n+1,) of a face/exit sequence."""
    c = faces[fs]
    r = np.arange(len(fs))
    left = np.concatenate([[c[0, (xs[0] + 2) % 4]], c[r, (xs + 1) % 4]])
    right = np.concatenate([[c[0, (xs[0] + 3) % 4]], c[r, xs]])
    return left, right


def _key(p: np.ndarray) -> np.ndarray:
    """Rounded (z, y, x) sort keys of points (N, 3) for deterministic geometric choices."""
    q = np.round(p, 6)
    return np.stack([q[:, 2], q[:, 1], q[:, 0]], axis=1)


def _lex_less(a: np.ndarray, b: np.ndarray) -> bool:
    for x, y in zip(a.tolist(), b.tolist()):
        if x != y:
            return x < y
    return False


def _orient(faces: np.ndarray, v: np.ndarray, fs: np.ndarray, xs: np.ndarray, closed: bool,
            ends: tuple[str, str]) -> tuple[np.ndarray, np.ndarray, tuple[str, str]]:
    """End ``a`` at the lower rung (open) or cut at the lowest rung going down-hill first (closed)."""
    left, right = _rails(faces, fs, xs)
    mids = _key(0.5 * (v[left] + v[right]))
    n = len(fs)
    if closed:
        r = int(np.lexsort(mids[:n].T[::-1])[0])
        fs, xs = np.roll(fs, -r), np.roll(xs, -r)
        mids = np.roll(mids[:n], -r, axis=0)
        if n > 2 and _lex_less(mids[n - 1], mids[1]):
            fs, xs = _reverse(fs, xs)
        return fs, xs, ends
    if _lex_less(mids[n], mids[0]):
        fs, xs = _reverse(fs, xs)
        ends = (ends[1], ends[0])
    return fs, xs, ends


def _reverse(fs: np.ndarray, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same strip walked the other way (exits become entries)."""
    return fs[::-1].copy(), ((xs + 2) % 4)[::-1].copy()


def _singular_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Interior vertices with an odd number of faces."""
    val = valence(faces, n_vertices)
    return np.flatnonzero((val % 2 == 1) & ~boundary_vertices(faces, n_vertices))


def extract_strips(vertices: np.ndarray, faces: np.ndarray, inner: str = "rings",
                   allow_discontinuous: bool = False) -> StripSet:
    """Both strip families of a quad mesh, labelled inner/outer, oriented and ordered.

    ``inner`` picks the inner (black) family: ``"rings"`` = the family with more closed strips
    (ties: edges 1/3, the paper's U rings), or the family crossing ``"edges-0-2"`` /
    ``"edges-1-3"``. Raises StripError on odd-valence vertices or clashing labels unless
    ``allow_discontinuous``, in which case strips break at the clashing edges.
    """
    if inner not in INNER_CHOICES:
        raise StripError(f"strips.inner must be one of {', '.join(INNER_CHOICES)}, got {inner!r}")
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    if f.ndim != 2 or f.shape[1] != 4 or not len(f):
        raise StripError("strips need a non-empty (F, 4) quad mesh")
    twin = twin_half_edges(f)
    walks = [_walk_family(f, twin, fam) for fam in (0, 1)]
    if inner == "rings":
        closed = [sum(w[2] for w in ws) for ws in walks]
        inner_family = 0 if closed[0] > closed[1] else 1
    else:
        inner_family = FAMILY_NAMES.index(inner)

    centre = v.mean(axis=0)
    built: list[list[Strip]] = [[], []]
    for fam in (inner_family, 1 - inner_family):
        colour = "inner" if fam == inner_family else "outer"
        items = []
        for fs, xs, closed_, ends in walks[fam]:
            fs, xs, ends = _orient(f, v, fs, xs, closed_, ends)
            left, right = _rails(f, fs, xs)
            c = v[f[fs]].mean(axis=(0, 1))
            ang = float(np.arctan2(c[1] - centre[1], c[0] - centre[0]))
            key = (round(float(c[2]), 3), round(ang, 6), int(fs.min()))
            items.append((key, Strip(fam, colour, fs, xs, left, right, closed_, ends)))
        items.sort(key=lambda it: it[0])
        built[colour == "outer"] = [s for _, s in items]
    strips = tuple(built[0] + built[1])

    nf = len(f)
    face_strip = np.full((nf, 2), -1, np.int64)
    face_pos = np.full((nf, 2), -1, np.int64)
    for i, s in enumerate(strips):
        col = 0 if s.colour == "inner" else 1
        face_strip[s.faces, col] = i
        face_pos[s.faces, col] = np.arange(s.n_quads)

    fam_strip = np.where(inner_family == 0, face_strip, face_strip[:, ::-1])
    h = np.arange(4 * nf)
    clash = np.flatnonzero((twin > h) & ((twin % 4) % 2 != h % 4 % 2))
    breaks = tuple(
        Break(
            edge=(int(f[hh // 4, hh % 4]), int(f[hh // 4, (hh % 4 + 1) % 4])),
            faces=(int(hh // 4), int(twin[hh] // 4)),
            strips=(int(fam_strip[hh // 4, hh % 4 % 2]), int(fam_strip[twin[hh] // 4, twin[hh] % 4 % 2])),
        )
        for hh in clash.tolist()
    )
    singular = _describe_singular(v, f, breaks, face_strip)
    result = StripSet(strips, inner_family, face_strip, face_pos, singular, breaks)
    if (singular or breaks) and not allow_discontinuous:
        raise StripError(_message(result), singular, breaks)
    return result


def _describe_singular(v: np.ndarray, f: np.ndarray, breaks: tuple[Break, ...],
                       face_strip: np.ndarray) -> tuple[SingularVertex, ...]:
    """Each odd interior vertex with the strips broken along the clash seam through it."""
    odd = _singular_vertices(f, len(v))
    if not len(odd):
        return ()
    parent = {}

    def find(a: int) -> int:
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for b in breaks:
        ra, rb = find(b.edge[0]), find(b.edge[1])
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    val = valence(f, len(v))
    out = []
    for vi in odd.tolist():
        root = find(vi)
        hit = sorted({s for b in breaks if find(b.edge[0]) == root for s in b.strips})
        if not hit:
            around = np.flatnonzero((f == vi).any(axis=1))
            hit = sorted(set(face_strip[around].reshape(-1).tolist()))
        p = v[vi]
        out.append(SingularVertex(vi, int(val[vi]), (float(p[0]), float(p[1]), float(p[2])), tuple(hit)))
    return tuple(out)


def _message(ss: StripSet) -> str:
    """One-line explanation of why the strip families are inconsistent."""
    if ss.singular:
        parts = []
        for s in ss.singular[:4]:
            names = ", ".join(ss.label(i) for i in s.strips[:6]) + (" ..." if len(s.strips) > 6 else "")
            x, y, z = s.position
            parts.append(f"vertex {s.vertex} (valence {s.valence}) at ({x:.1f}, {y:.1f}, {z:.1f}) breaks {names}")
        more = f"; and {len(ss.singular) - 4} more" if len(ss.singular) > 4 else ""
        return (
            f"{len(ss.singular)} odd-valence vertices make the strip directions inconsistent: "
            + "; ".join(parts) + more
            + " -- remesh so every interior vertex has an even number of faces, or set "
            "strips.allow_discontinuous = true to let strips break there"
        )
    b = ss.breaks[0]
    return (
        f"face corner order clashes at {len(ss.breaks)} edges, e.g. edge {b.edge[0]}-{b.edge[1]} between "
        f"faces {b.faces[0]} and {b.faces[1]} (edge 0/2 in one, 1/3 in the other) -- rotate the faces' corner "
        "order so edges 0/2 line up, or set strips.allow_discontinuous = true to let strips break there"
    )
