"""Project files: defaults, located errors, suggestions, budgets, paths, schema."""

from __future__ import annotations

import json

import pytest

from occa_build.driver import safe_name
from occa_build.errors import UserError
from occa_build.load import key_lines, load
from occa_build.spec import Project

GOOD = """\
[project]
name = "demo"

[topology]
kind = "catenoid"
radius = 150
separation = 150

[sheet]
width = 1600
height = 1000
"""


def error_of(project_file, text: str) -> str:
    with pytest.raises(UserError) as exc:
        load(project_file(text))
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_required_key_names_exist_with_defaults():
    p = Project()
    assert (p.sheet.width, p.sheet.height) == (1000.0, 1600.0)
    assert p.material.name and p.material.thickness > 0
    assert p.cutter.kind in ("laser", "knife", "router")
    assert p.project.name


def test_good_file_loads_and_name_defaults_to_file_stem(project_file):
    assert load(project_file(GOOD)).spec.project.name == "demo"
    assert load(project_file("[sheet]\nwidth = 900\n", name="my-node.toml")).spec.project.name == "my-node"


def test_negative_value_has_file_line_key_and_expectation(project_file):
    msg = error_of(project_file, GOOD.replace("height = 1000", "height = -3"))
    assert msg == "occa.toml:11: sheet.height: expected a positive number, got -3"


def test_unknown_key_suggests_nearest(project_file):
    msg = error_of(project_file, GOOD.replace("height = 1000", "heigth = 1000"))
    assert msg == "occa.toml:11: sheet.heigth: unknown key (did you mean 'height'?)"
    msg = error_of(project_file, GOOD + "\n[rivet]\ndiameter = 4\n")
    assert "rivet" in msg and "did you mean 'rivets'?" in msg and msg.startswith("occa.toml:13:")


def test_unknown_kind_and_literal_suggest(project_file):
    msg = error_of(project_file, GOOD.replace('"catenoid"', '"catenod"'))
    assert msg.startswith("occa.toml:5: topology.kind: unknown kind 'catenod'") and "did you mean 'catenoid'" in msg
    msg = error_of(project_file, GOOD + '[cutter]\nkind = "lazer"\n')
    assert msg.startswith("occa.toml:13: cutter.kind:") and "did you mean 'laser'" in msg


def test_inline_and_dotted_keys_are_located(project_file):
    msg = error_of(project_file, 'name_x = 1\nsheet.width = -1\n')
    assert msg.startswith("occa.toml:1: name_x: unknown key")
    msg = error_of(project_file, 'sheet.width = -1\n')
    assert msg == "occa.toml:1: sheet.width: expected a positive number, got -1"
    msg = error_of(project_file, 'topology = { kind = "catenoid", radious = 3 }\n')
    assert msg.startswith("occa.toml:1: topology.radious: unknown key (did you mean 'radius'?)")


def test_wrong_types_and_nan(project_file):
    assert error_of(project_file, "[topology]\naround = 2.5\n") == (
        "occa.toml:2: topology.around: expected a whole number, got 2.5")
    assert error_of(project_file, "[sheet]\nwidth = nan\n") == (
        "occa.toml:2: sheet.width: expected a finite number, got nan")
    assert error_of(project_file, "[assembly]\nbox = [1, 2]\n").startswith("occa.toml:2: assembly.box[2]:")


def test_toml_syntax_error_has_line_and_column(project_file):
    msg = error_of(project_file, "[sheet]\nwidth = = 3\n")
    assert msg.startswith("occa.toml:2:") and "invalid TOML" in msg


def test_face_budget_refused_before_allocation(project_file):
    msg = error_of(project_file, "[topology]\naround = 2000\nalong = 2000\n")  # 4e6 quads
    assert msg.startswith("occa.toml:1: topology: makes 4,000,000 quads, over limits.max_faces")
    base = Project().topology.base_faces()
    levels = next(k for k in range(1, 20) if base * 4**k > Project().limits.max_faces)
    steps = ", ".join(['"catmull-clark"'] * levels)
    msg = error_of(project_file, f"[subdivision]\nsteps = [{steps}]\n")
    assert msg.startswith(f"occa.toml:2: subdivision.steps: would make {base * 4**levels:,} quads")


def test_paths_may_not_escape_the_project_folder(project_file, tmp_path):
    msg = error_of(project_file, '[capture]\ncalibration = "../elsewhere/cam.json"\n')
    assert msg.startswith("occa.toml:2: capture.calibration:") and "outside the project folder" in msg
    assert "--allow-outside" in msg
    error_of(project_file, '[capture]\ncalibration = "/etc/passwd"\n')
    loaded = load(project_file('[capture]\ncalibration = "cams/cam.json"\n'))
    assert loaded.resolve(loaded.spec.capture.calibration) == (tmp_path / "cams" / "cam.json").resolve()
    outside = load(project_file('[capture]\ncalibration = "../x.json"\n'), allow_outside=True)
    assert outside.spec.capture.calibration == "../x.json"


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(UserError, match="no such project file"):
        load(tmp_path / "nope.toml")
    (tmp_path / "bin.toml").write_bytes(b"a = 1\n\xff\xfe")
    with pytest.raises(UserError, match=r"bin.toml:2: not UTF-8"):
        load(tmp_path / "bin.toml")


def test_key_lines_tracks_tables_and_arrays_of_tables():
    src = '[a]\nx = 1\n[[b]]\ny = 2\n[[b]]\ny = 3\n[c.d]\n"q k" = [\n 1,\n]\nz = 4\n'
    lines = key_lines(src)
    assert lines[("a", "x")] == 2
    assert lines[("b", 0, "y")] == 4 and lines[("b", 1, "y")] == 6
    assert lines[("c", "d", "q k")] == 8 and lines[("c", "d", "z")] == 11


def test_schema_describes_every_field():
    schema = Project.model_json_schema()

    def walk(node, where):
        for name, prop in node.get("properties", {}).items():
            assert prop.get("description") or "$ref" in prop or "allOf" in prop, f"{where}.{name} has no description"

    walk(schema, "project")
    for name, sub in schema.get("$defs", {}).items():
        walk(sub, name)
    json.dumps(schema)


@pytest.mark.parametrize("text, expected", [
    ("demo", "demo"), ("../../etc", "etc"), ("a/b\\c", "a-b-c"), ("..", "project"),
    ("Occa <installation> 2023", "Occa-installation-2023"), (".hidden", "hidden"), ("a..b", "a.b"),
])
def test_safe_name(text, expected):
    assert safe_name(text) == expected
    assert "/" not in safe_name(text) and ".." not in safe_name(text)


def test_bay_defaults_to_the_usable_sheet_and_may_not_exceed_it(project_file):
    assert load(project_file("[sheet]\nwidth = 600\nheight = 700\nmargin = 5\n")).spec.cutter.bay == (590.0, 690.0)
    assert load(project_file("[sheet]\nwidth = 600\nheight = 600\n[cutter]\nbay = [580, 500]\n")).spec.cutter.bay \
        == (580.0, 500.0)
    msg = error_of(project_file, "[sheet]\nwidth = 600\nheight = 600\n[cutter]\nbay = [980, 1580]\n")
    assert "cutter.bay: 980 x 1580 mm parts would not fit the sheet's usable 580 x 580 mm" in msg
    assert msg.startswith("occa.toml:")


def test_splice_cost_is_off_by_default_and_a_fraction_of_the_bay(project_file):
    assert load(project_file(GOOD)).spec.strips.splice_cost is None
    assert load(project_file("[strips]\nsplice_cost = 0.15\n")).spec.strips.splice_cost == 0.15
    assert error_of(project_file, "[strips]\nsplice_cost = 0\n") == \
        "occa.toml:2: strips.splice_cost: expected a positive number, got 0"
    assert error_of(project_file, "[strips]\nsplice_cost = 1.5\n") == \
        "occa.toml:2: strips.splice_cost: expected a number <= 1.0, got 1.5"


def test_pvc_on_a_laser_is_refused_when_the_project_loads(project_file):
    laser = GOOD + '\n[material]\nname = "PVC"\n\n[cutter]\nkind = "laser"\nkerf = 0.2\n'
    msg = error_of(project_file, laser)
    assert msg.startswith("occa.toml:17: cutter.kind: PVC must not be laser cut")
    assert "hydrogen chloride" in msg and "'knife'" in msg and "PETG" in msg and "\n" not in msg
    assert load(project_file(laser + "fume_extraction_rated = true\n")).spec.cutter.kind == "laser"
    assert load(project_file(laser.replace('"PVC"', '"PETG"'))).spec.material.name == "PETG"
    msg = error_of(project_file, GOOD + '\n[material]\nname = "unobtainium"\n')
    assert msg.startswith("occa.toml:14: material.name: unknown material 'unobtainium'")
