"""Hanging points: on the upper side, loads non-negative, in equilibrium, summing to the weight."""

from __future__ import annotations

import numpy as np
import pytest
from assemblykit import occa_assembly, occa_kit

from occa_build.assembly.kit import Kit
from occa_build.assembly.suspension import SuspensionError, suspend

G = 9.80665


def _com(kit):
    c = np.stack([kit.points(i).mean(axis=0) for i in range(kit.n_strips)])
    return (c * kit.mass[:, None]).sum(axis=0) / kit.mass.sum()


def _equilibrium(kit, sus):
    f = np.array([p.load_n for p in sus.points])
    xy = np.array([p.position[:2] for p in sus.points])
    weight = kit.mass.sum() * G
    assert np.all(f >= 0)
    assert f.sum() == pytest.approx(weight, rel=1e-6)
    assert sum(p.load_kg for p in sus.points) == pytest.approx(kit.mass.sum(), rel=1e-6)
    moment = (f[:, None] * (xy - _com(kit)[:2])).sum(axis=0)
    assert np.abs(moment).max() < 1e-4 * weight * np.ptp(kit.rivet_centres[:, :2], axis=0).max()
    return f


def test_occa_four_points_share_the_weight():
    kit, _, _, sus = occa_assembly()
    assert len(sus.points) == 4
    assert len({p.rivet for p in sus.points}) == 4
    f = _equilibrium(kit, sus)
    assert f.max() < 1.5 * f.mean()
    z = kit.rivet_centres[:, 2]
    for p in sus.points:
        assert np.allclose(p.position, kit.rivet_centres[p.rivet])
        assert p.position[2] >= np.median(z)
        d = np.linalg.norm(kit.rivet_centres[:, :2] - np.array(p.position[:2]), axis=1)
        above = (d < 50.0) & (z > p.position[2] + 1.0)
        assert not above.any()


def _square_kit(weights):
    """Four light strips at the corners of a square, each riveted to a middle strip."""
    corners = np.array([[0, 0, 100], [1000, 0, 100], [1000, 1000, 100], [0, 1000, 100]], float)
    quad = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], float) - 5
    ribbons = [(c + quad)[None] for c in corners] + [(np.array([500.0, 500.0, 0.0]) + quad)[None]]
    return Kit(("W-1", "W-2", "W-3", "W-4", "B-1"), ("outer",) * 4 + ("inner",), np.array(weights, float),
               np.full(5, 10.0), tuple(ribbons), corners, np.full(4, 4), np.arange(4))


def test_symmetric_square_gives_equal_loads():
    kit = _square_kit([1, 1, 1, 1, 4])
    sus = suspend(kit, 4, top=1.0)
    f = _equilibrium(kit, sus)
    assert np.allclose(f, f.mean(), rtol=1e-6)


def test_three_points_are_statically_determinate():
    kit = _square_kit([1, 1, 1, 1, 2])
    sus = suspend(kit, 3, top=1.0)
    f = _equilibrium(kit, sus)
    xy = np.array([p.position[:2] for p in sus.points])
    a = np.vstack([np.ones(3), xy.T])
    exact = np.linalg.solve(a, np.r_[1.0, _com(kit)[:2]]) * kit.mass.sum() * G
    assert np.allclose(f, exact, rtol=1e-6)


def test_a_single_point_cannot_hold_the_occa_level():
    with pytest.raises(SuspensionError, match="centre of mass"):
        suspend(occa_kit(), 1)
