"""Material catalogue, cutter rules and the PVC-on-laser safety check."""

from __future__ import annotations

import numpy as np
import pytest

from occa_build.errors import UserError
from occa_build.fabrication.materials import (Cutter, CutterError, LaserSafetyError, MaterialError, check_holes,
                                              check_safety, drill_mask, find_material, prepare_parts)
from synthparts import strip_part


def test_lookup_is_case_insensitive_and_aliases_work():
    assert find_material("pvc").name == "PVC"
    assert find_material("  Petg ").name == "PETG"
    assert find_material("PMMA").name == "acrylic"
    assert find_material("PVC").chlorinated


def test_unknown_material_suggests_a_name():
    with pytest.raises(MaterialError, match="did you mean 'PETG'"):
        find_material("PETGG")
    with pytest.raises(UserError):
        find_material("unobtainium")


def test_material_given_in_full_and_density_override():
    m = find_material("Dibond", density=1500.0)
    assert m.name == "Dibond" and m.density == 1500.0
    assert find_material("PP", density=950.0).density == 950.0
    assert m.mass_kg(1e6, 2.0) == pytest.approx(1500.0 * 1.0 * 0.002)


def test_thickness_outside_catalogue_range():
    with pytest.raises(MaterialError, match="thick"):
        find_material("PVC", thickness=40.0)


def test_pvc_on_laser_is_refused_with_reason_and_alternatives():
    with pytest.raises(LaserSafetyError) as err:
        check_safety(find_material("PVC"), Cutter("laser", kerf=0.2))
    msg = str(err.value)
    assert "\n" not in msg
    assert "hydrogen chloride" in msg and "chlorine" in msg
    assert "knife" in msg and "PP" in msg and "PETG" in msg
    assert isinstance(err.value, UserError)


def test_pvc_on_laser_with_rated_fume_extraction_passes():
    check_safety(find_material("PVC"), Cutter("laser", kerf=0.2, fume_extraction_rated=True))


def test_pvc_on_knife_and_router_pass_and_petg_on_laser_passes():
    check_safety(find_material("PVC"), Cutter("knife"))
    check_safety(find_material("PVC foam"), Cutter("router"))
    check_safety(find_material("PETG"), Cutter("laser", kerf=0.15))


def test_every_chlorinated_material_is_refused_on_laser():
    from occa_build.fabrication.materials import CATALOGUE

    for m in CATALOGUE:
        if m.chlorinated:
            with pytest.raises(LaserSafetyError):
                check_safety(m, Cutter("laser"))


def test_knife_rejects_small_holes_naming_the_part():
    ok = strip_part("W-001", "outer", 400, 50, hole=4.1)
    tiny = strip_part("W-002", "outer", 400, 50, hole=1.5)
    check_holes([ok], Cutter("knife", min_hole=2.0))
    with pytest.raises(CutterError, match="W-002"):
        check_holes([ok, tiny], Cutter("knife", min_hole=2.0))
    check_holes([tiny], Cutter("laser"))


def test_router_small_holes_become_drill_points_and_corners_round():
    p = strip_part("B-001", "inner", 400, 50, hole=4.1)
    assert drill_mask(p, Cutter("router", tool_diameter=6.0)).all()
    assert not drill_mask(p, Cutter("router", tool_diameter=3.0)).any()
    notch = np.array([[0, 0], [100, 0], [100, 50], [60, 50], [60, 20], [40, 20], [40, 50], [0, 50]], float)
    from dataclasses import replace

    from shapely import Polygon

    (routed,) = prepare_parts([replace(p, outline=notch)], Cutter("router", tool_diameter=6.0))
    added = Polygon(routed.outline).area - Polygon(notch).area
    assert 0 < added < 2 * (3.0 ** 2) * (1 - np.pi / 4) + 0.5


def test_cutter_rejects_bad_kind():
    with pytest.raises(CutterError):
        Cutter("waterjet")  # type: ignore[arg-type]
