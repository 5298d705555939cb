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


def half_edges(faces: np.ndarray) -> np.ndarray:
    """All directed face edges, (4F, 2), ordered face by face, corner by corner."""
    return np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)


def edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) sorted, and for each half-edge its edge index (4F,)."""
    he = np.sort(half_edges(faces), axis=1)
    uniq, inverse = np.unique(he, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)


def edge_face_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges and how many faces use each (1 = boundary, 2 = interior, >2 non-manifold)."""
    uniq, inverse = edges(faces)
    return uniq, np.bincount(inverse, minlength=len(uniq))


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


def valence(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Number of faces around each vertex."""
    return np.bincount(faces.reshape(-1), minlength=n_vertices)


def euler_characteristic(faces: np.ndarray, n_vertices: int | None = None) -> int:
    """V - E + F, counting only vertices used by a face unless ``n_vertices`` is given."""
    n_v = len(np.unique(faces)) if n_vertices is None else n_vertices
    return int(n_v - len(edges(faces)[0]) + len(faces))
