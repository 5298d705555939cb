"""Hanging points: rivets on the upper side whose vertical cables share the weight evenly.

Candidates are rivets in the upper part with no rivet above them within one rivet spacing in
plan (a cable can drop onto them). Cable forces are vertical, so equilibrium is three
equations (total force, two moments about the centre of mass); with more than three cables
the loads are statically indeterminate and the proposal is the minimum-norm non-negative
solution, the one turnbuckles should be trimmed to. Points are chosen by farthest-point
sampling in plan, then improved by swaps: even loads first, then a wide footprint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError, cKDTree

from occa_build.assembly.kit import Kit, KitError

G = 9.80665


class SuspensionError(KitError):
    """No set of upper points can carry the structure level."""


@dataclass(frozen=True)
class HangPoint:
    """One cable: the rivet it holds, its position (mm) and its share of the weight."""

    rivet: int
    position: tuple[float, float, float]
    load_n: float
    load_kg: float


@dataclass(frozen=True)
class Suspension:
    """The proposed cables, the centre of mass and how well they hold it."""

    points: tuple[HangPoint, ...]
    centre_of_mass: tuple[float, float, float]
    mass_kg: float
    weight_n: float
    margin_mm: float
    residual_n: float


def centre_of_mass(kit: Kit) -> np.ndarray:
    """Mass-weighted mean of strip ribbon centroids."""
    return (kit.centroids() * kit.mass[:, None]).sum(axis=0) / kit.mass.sum()


def candidates(centres: np.ndarray, top: float = 0.5) -> np.ndarray:
    """Rivets in the upper ``top`` of the height with nothing above them within one spacing in plan."""
    if len(centres) < 2:
        return np.arange(len(centres))
    tree = cKDTree(centres)
    spacing = float(np.median(tree.query(centres, k=2)[0][:, 1]))
    plan = cKDTree(centres[:, :2])
    z = centres[:, 2]
    height = float(np.ptp(z))
    upper = z >= z.max() - top * height - 1e-9
    exposed = np.ones(len(centres), bool)
    for i, near in enumerate(plan.query_ball_point(centres[:, :2], r=spacing)):
        exposed[i] = not np.any(z[near] > z[i] + 1e-6 * max(height, 1.0))
    pick = np.flatnonzero(upper & exposed)
    return pick if len(pick) else np.flatnonzero(exposed)


def loads(xy: np.ndarray, com: np.ndarray) -> tuple[np.ndarray, float]:
    """Minimum-norm non-negative fractions of the weight at plan points ``xy``; and the residual.

    The residual (fraction of the weight, force plus moment arm over the plan size) is zero
    when the centre of mass lies over the points' convex hull.
    """
    scale = max(float(np.ptp(xy, axis=0).max()), 1.0)
    a = np.vstack([np.ones(len(xy)), ((xy - com) / scale).T])
    b = np.array([1.0, 0.0, 0.0])
    big = 1e4
    f, _ = nnls(np.vstack([big * a, np.eye(len(xy)) * 1e-3]), np.concatenate([big * b, np.zeros(len(xy))]))
    if np.linalg.norm(a @ f - b) < 1e-4:
        f = _polish(a, b, f)
    return f, float(np.linalg.norm(a @ f - b))


def _polish(a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Exact minimum-norm solution on the support nnls found."""
    s = f > 1e-12
    sub = a[:, s]
    x = sub.T @ np.linalg.lstsq(sub @ sub.T, b, rcond=None)[0]
    if np.all(x >= -1e-12):
        out = np.zeros_like(f)
        out[s] = np.maximum(x, 0.0)
        return out
    return f


def _margin(xy: np.ndarray, com: np.ndarray) -> float:
    """Plan distance from the centre of mass to the hull edge (negative outside, 0 if degenerate)."""
    if len(xy) < 3:
        return 0.0
    try:
        hull = ConvexHull(xy)
    except QhullError:
        return 0.0
    eq = hull.equations
    return float(-(eq[:, :2] @ com + eq[:, 2]).max())


def _score(xy: np.ndarray, com: np.ndarray, plan_size: float) -> tuple[float, float, float]:
    """(residual, load spread, -footprint): smaller is better, spread rounded to 1 %."""
    f, res = loads(xy, com)
    spread = float(f.max() * len(f) - 1.0)
    return (round(res, 4), round(spread, 2), -round(_margin(xy, com) / plan_size, 3))


def suspend(kit: Kit, n_points: int = 4, top: float = 0.5, sweeps: int = 20) -> Suspension:
    """Propose ``n_points`` hanging rivets and their loads (N and kg)."""
    if n_points < 1:
        raise SuspensionError("need at least one hanging point")
    if kit.n_rivets < n_points:
        raise SuspensionError(f"{n_points} hanging points asked for but the kit has {kit.n_rivets} rivets")
    centres = kit.rivet_centres
    com = centre_of_mass(kit)
    cand = candidates(centres, top)
    if len(cand) < n_points:
        cand = np.argsort(-centres[:, 2], kind="stable")[: max(n_points, 3 * n_points)]
    xy = centres[cand, :2]
    c2 = com[:2]
    plan_size = max(float(np.ptp(centres[:, :2], axis=0).max()), 1.0)
    if n_points == 1:
        chosen = [int(np.lexsort((cand, np.linalg.norm(xy - c2, axis=1)))[0])]
    else:
        d = np.linalg.norm(xy - c2, axis=1)
        chosen = [int(np.lexsort((cand, -d))[0])]
        dist = np.linalg.norm(xy - xy[chosen[0]], axis=1)
        for _ in range(n_points - 1):
            dist[chosen] = -1.0
            nxt = int(np.argmax(dist))
            chosen.append(nxt)
            dist = np.minimum(dist, np.linalg.norm(xy - xy[nxt], axis=1))
        best = _score(xy[chosen], c2, plan_size)
        for _ in range(sweeps):
            improved = False
            for i in range(n_points):
                for c in range(len(cand)):
                    if c in chosen:
                        continue
                    trial = chosen[:i] + [c] + chosen[i + 1:]
                    s = _score(xy[trial], c2, plan_size)
                    if s < best:
                        best, chosen, improved = s, trial, True
            if not improved:
                break
    chosen = sorted(chosen, key=lambda c: (float(np.arctan2(xy[c, 1] - c2[1], xy[c, 0] - c2[0])), int(cand[c])))
    f, res = loads(xy[chosen], c2)
    mass = float(kit.mass.sum())
    if res > 1e-3:
        raise SuspensionError(
            f"the centre of mass ({com[0]:.0f}, {com[1]:.0f}) mm is not over {n_points} upper rivets' "
            f"footprint; use more hanging points")
    weight = mass * G
    points = tuple(HangPoint(int(cand[c]), tuple(float(v) for v in centres[cand[c]]), float(fi * weight),
                             float(fi * mass)) for c, fi in zip(chosen, f))
    return Suspension(points, tuple(float(v) for v in com), mass, weight, _margin(xy[chosen], c2), float(res * weight))
