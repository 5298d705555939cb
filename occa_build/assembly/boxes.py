"""Bounding boxes of point sets and whether they go into a transport box in some orientation."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BoxFit:
    """Sorted extents (mm, largest first) of the best frame tried, and how far over the box."""

    extents: tuple[float, float, float]
    frame: str
    excess: float

    @property
    def fits(self) -> bool:
        return self.excess <= 1e-6


def over(extents: np.ndarray, box: np.ndarray) -> float:
    """How many mm the box is too small, the extents and the box both sorted largest first."""
    return float(max(0.0, np.max(np.sort(extents)[::-1] - np.sort(box)[::-1])))


def bounds_fit(lo: np.ndarray, hi: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Whether axis-aligned bounds ``lo`` to ``hi`` (..., 3) go into the box with their axes in some order."""
    return (np.sort(hi - lo, axis=-1)[..., ::-1] - np.sort(box)[::-1]).max(axis=-1) <= 0.0


def axis_extents(points: np.ndarray) -> np.ndarray:
    """Axis-aligned extents."""
    return np.ptp(points, axis=0)


def pca_extents(points: np.ndarray) -> np.ndarray:
    """Extents along the principal axes of the points."""
    q = points - points.mean(axis=0)
    _, vecs = np.linalg.eigh(q.T @ q)
    return np.ptp(q @ vecs, axis=0)


def min_volume_extents(points: np.ndarray) -> np.ndarray:
    """Extents of trimesh's minimum-volume oriented box (falls back to PCA for flat sets)."""
    import trimesh

    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            _, ext = trimesh.bounds.oriented_bounds(points)
        ext = np.asarray(ext, np.float64)
        return ext if np.all(np.isfinite(ext)) else pca_extents(points)
    except Exception:  # degenerate hull: coplanar or too few points
        return pca_extents(points)


def hull_points(points: np.ndarray) -> np.ndarray:
    """The points on the convex hull (all of them if the hull is degenerate): same boxes, fewer points."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return points[np.sort(ConvexHull(points).vertices)]
    except (QhullError, ValueError):
        return np.unique(points, axis=0)


def _turns() -> np.ndarray:
    """Rotations (F, 3, 3) about each principal axis by 22.5, 45 and 67.5 degrees, plus identity."""
    mats = [np.eye(3)]
    for axis in range(3):
        i, j = [k for k in range(3) if k != axis]
        for deg in (22.5, 45.0, 67.5):
            c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
            r = np.eye(3)
            r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
            mats.append(r)
    return np.stack(mats)


TURNS = _turns()


def quick_over(points: np.ndarray, box: np.ndarray) -> float:
    """Smallest excess over the axis-aligned frame and ten frames around the principal axes.

    Cheap enough for a local search; the minimum-volume box is only tried in :func:`best_fit`.
    """
    q = points - points.mean(axis=0)
    _, vecs = np.linalg.eigh(q.T @ q)
    frames = np.concatenate([np.eye(3)[None], vecs[None] @ TURNS])
    proj = np.matmul(q[None], frames)
    ext = np.sort(proj.max(axis=1) - proj.min(axis=1), axis=1)[:, ::-1]
    return float(max(0.0, (ext - np.sort(box)[::-1]).max(axis=1).min()))


def quick_over_many(sets: Sequence[np.ndarray], box: np.ndarray) -> np.ndarray:
    """:func:`quick_over` of each of the (non-empty) point sets, all in one vectorised pass."""
    sizes = np.array([len(p) for p in sets], np.int64)
    if not len(sizes):
        return np.zeros(0)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    run = np.repeat(np.arange(len(sizes)), sizes)
    p = np.concatenate(sets).T.copy()
    q = p - (np.add.reduceat(p, starts, axis=1) / sizes)[:, run]
    _, vecs = np.linalg.eigh(np.add.reduceat(q[:, None] * q[None], starts, axis=2).transpose(2, 0, 1))
    pca = (q[:, None] * vecs.transpose(1, 2, 0)[:, :, run]).sum(axis=0)
    proj = np.concatenate([q, TURNS.transpose(0, 2, 1).reshape(-1, 3) @ pca])
    ext = (np.maximum.reduceat(proj, starts, axis=1) - np.minimum.reduceat(proj, starts, axis=1)).T
    ext = np.sort(ext.reshape(len(sizes), -1, 3), axis=2)[:, :, ::-1]
    return np.maximum(0.0, (ext - np.sort(box)[::-1]).max(axis=2).min(axis=1))


def best_fit(points: np.ndarray, box: np.ndarray) -> BoxFit:
    """Best of the axis-aligned, PCA and minimum-volume frames for ``points`` in ``box``."""
    box = np.asarray(box, np.float64)
    frames = {"axis-aligned": axis_extents(points), "principal axes": pca_extents(points),
              "minimum volume": min_volume_extents(points)}
    scored = sorted(frames.items(), key=lambda kv: (over(kv[1], box), float(np.prod(kv[1]))))
    name, ext = scored[0]
    e = np.sort(ext)[::-1]
    return BoxFit((float(e[0]), float(e[1]), float(e[2])), name, over(ext, box))
