"""Quad mesh as plain numpy arrays: (V, 3) float vertices, (F, 4) int faces.

Faces are counter-clockwise seen from the outside; edge ``i`` of a face runs from corner ``i``
to corner ``i + 1``. Edges 0/2 form one strip direction and 1/3 the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class QuadMesh:
    """An immutable quad mesh; ``fixed`` marks vertices held by the boundary."""

    vertices: np.ndarray
    faces: np.ndarray
    fixed: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must be (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 4:
            raise ValueError(f"faces must be (F, 4), got {f.shape}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("face index out of range")
        fx = np.zeros(len(v), bool) if self.fixed is None else np.asarray(self.fixed, bool)
        if fx.shape != (len(v),):
            raise ValueError(f"fixed must be (V,), got {fx.shape}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "fixed", fx)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def with_vertices(self, vertices: np.ndarray) -> QuadMesh:
        """Same connectivity and fixed mask, new positions."""
        return QuadMesh(vertices, self.faces, self.fixed)


def half_edges(faces: np.ndarray) -> np.ndarray:
    """All directed face edges, (4F, 2), ordered face by face, corner by corner."""
    return np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)


def _edge_keys(he: np.ndarray) -> tuple[np.ndarray, int]:
    """Undirected int64 key ``min * n + max`` per half-edge (fast 1-D unique instead of rows)."""
    n = int(he.max()) + 1 if he.size else 1
    lo = np.minimum(he[:, 0], he[:, 1])
    hi = np.maximum(he[:, 0], he[:, 1])
    return lo * n + hi, n


def edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) sorted, and for each half-edge its edge index (4F,)."""
    he = half_edges(np.asarray(faces, dtype=np.int64))
    if not len(he):
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    keys, n = _edge_keys(he)
    uniq, inverse = np.unique(keys, return_inverse=True)
    return np.stack([uniq // n, uniq % n], axis=1), inverse.reshape(-1)


def edge_face_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges and how many faces use each (1 = boundary, 2 = interior, >2 non-manifold)."""
    uniq, inverse = edges(faces)
    return uniq, np.bincount(inverse, minlength=len(uniq))


def twin_half_edges(faces: np.ndarray) -> np.ndarray:
    """(4F,) index of the opposite half-edge of every half-edge, -1 on the boundary.

    Raises ValueError on an edge shared by more than two faces.
    """
    _, inverse = edges(faces)
    counts = np.bincount(inverse)
    if counts.size and counts.max() > 2:
        bad = int(np.flatnonzero(counts > 2)[0])
        raise ValueError(f"edge {bad} is shared by {counts[bad]} faces (non-manifold)")
    order = np.argsort(inverse, kind="stable")
    sorted_edge = inverse[order]
    pair = np.flatnonzero(sorted_edge[1:] == sorted_edge[:-1])
    twin = np.full(len(inverse), -1, np.int64)
    a, b = order[pair], order[pair + 1]
    twin[a] = b
    twin[b] = a
    return twin


def face_adjacency(faces: np.ndarray) -> np.ndarray:
    """(F, 4) index of the face across edge ``i`` of each face, -1 on the boundary.

    Raises ValueError on an edge shared by more than two faces.
    """
    twin = twin_half_edges(faces)
    return np.where(twin >= 0, twin // 4, -1).reshape(-1, 4)


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed boundary half-edges (B, 2), in face orientation."""
    he = half_edges(faces)
    _, inverse = edges(faces)
    counts = np.bincount(inverse)
    return he[counts[inverse] == 1]


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed boundary loops as vertex index arrays, each starting at its smallest index."""
    be = boundary_edges(faces)
    nxt = dict(zip(be[:, 0].tolist(), be[:, 1].tolist()))
    if len(nxt) != len(be):
        raise ValueError("boundary is not manifold: a vertex starts two boundary edges")
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def boundary_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Boolean mask of vertices on a naked edge."""
    mask = np.zeros(n_vertices, bool)
    mask[boundary_edges(faces).reshape(-1)] = True
    return mask


def valence(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Number of faces around each vertex."""
    return np.bincount(faces.reshape(-1), minlength=n_vertices)


def euler_characteristic(faces: np.ndarray, n_vertices: int | None = None) -> int:
    """V - E + F, counting only vertices used by a face unless ``n_vertices`` is given."""
    n_v = len(np.unique(faces)) if n_vertices is None else n_vertices
    return int(n_v - len(edges(faces)[0]) + len(faces))


def check_manifold(faces: np.ndarray) -> None:
    """Raise ValueError naming the first face/edge that is degenerate, non-manifold or mis-oriented."""
    faces = np.asarray(faces, dtype=np.int64)
    srt = np.sort(faces, axis=1)
    dup = np.flatnonzero((srt[:, 1:] == srt[:, :-1]).any(axis=1))
    if dup.size:
        f = int(dup[0])
        raise ValueError(f"face {f} repeats a vertex: {faces[f].tolist()}")
    he = half_edges(faces)
    uniq, inverse = edges(faces)
    counts = np.bincount(inverse, minlength=len(uniq))
    if counts.size and counts.max() > 2:
        e = int(np.flatnonzero(counts > 2)[0])
        users = (np.flatnonzero(inverse == e) // 4).tolist()
        raise ValueError(
            f"edge {e} ({uniq[e, 0]}-{uniq[e, 1]}) is shared by {counts[e]} faces {users}: "
            "a quad mesh for strips must be manifold (at most two faces per edge)"
        )
    keys = he[:, 0] * (int(he.max()) + 1) + he[:, 1]
    order = np.argsort(keys, kind="stable")
    same = np.flatnonzero(keys[order][1:] == keys[order][:-1])
    if same.size:
        h = int(order[same[0] + 1])
        a, b = he[h].tolist()
        raise ValueError(
            f"edge {a}-{b} runs the same way in faces {int(order[same[0]]) // 4} and {h // 4}: "
            "faces must be consistently oriented"
        )


def strips(faces: np.ndarray, crossing: int) -> list[tuple[np.ndarray, bool]]:
    """Quad strips that cross edges ``crossing`` and ``crossing + 2`` of each face, in order.

    ``crossing = 0`` gives the outer (V) strips, ``1`` the inner (U) ring strips. Each strip is
    ``(face indices, closed)``; open strips start at a boundary edge. Every face lies on
    exactly one strip of each family.
    """
    faces = np.asarray(faces, np.int64)
    adj = face_adjacency(faces)
    he = half_edges(faces).reshape(-1, 4, 2)
    seen = np.zeros(len(faces), bool)
    out: list[tuple[np.ndarray, bool]] = []

    def entry(g: int, f: int, e: int) -> int:
        a, b = he[f, e]
        return int(np.flatnonzero((he[g, :, 0] == b) & (he[g, :, 1] == a))[0])

    def walk(f: int, exit_edge: int) -> tuple[list[int], bool]:
        seq, e, start = [], exit_edge, f
        while True:
            g = int(adj[f, e])
            if g < 0:
                return seq, False
            if g == start or seen[g]:
                return seq, True
            k = entry(g, f, e)
            seq.append(g)
            f, e = g, (k + 2) % 4

    for f in range(len(faces)):
        if seen[f]:
            continue
        fwd, closed = walk(f, crossing + 2)
        seq = [f] + fwd
        if not closed:
            back, _ = walk(f, crossing)
            seq = back[::-1] + seq
        idx = np.asarray(seq, np.int64)
        seen[idx] = True
        out.append((idx, closed))
    return out
