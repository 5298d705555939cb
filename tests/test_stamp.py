"""The no-op check: an unchanged rebuild returns from the stamp; any change falls back to the full build."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from conftest import tree_bytes
from occa_build.engine import stamp
from test_cli import CATENOID, build


@pytest.fixture
def proj(tmp_path: Path) -> Path:
    path = tmp_path / "catenoid.toml"
    path.write_text(CATENOID)
    return path


def _out(proj: Path) -> Path:
    return proj.parent / "build" / "catenoid"


def _bump_mtime(path: Path) -> None:
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))


def test_unchanged_rebuild_is_answered_by_the_stamp(proj):
    build(proj)
    first = tree_bytes(_out(proj))
    res = build(proj)
    assert "(up to date)" in res.stdout and "0 ran" in res.stdout
    report = json.loads((_out(proj) / "report.json").read_text())
    assert {t["status"] for t in report["tasks"].values()} == {"cached"}
    assert tree_bytes(_out(proj)) == first
    assert "(up to date)" in build(proj).stdout


def test_a_changed_project_runs_the_full_build(proj):
    build(proj)
    text = proj.read_text()
    assert "time_budget = 0.5" in text
    proj.write_text(text.replace("time_budget = 0.5", "time_budget = 0.6"))
    res = build(proj)
    assert "(up to date)" not in res.stdout and "0 ran" not in res.stdout
    assert "(up to date)" in build(proj).stdout
    proj.write_text(proj.read_text() + "# a comment changes no key\n")
    res = build(proj)
    assert "(up to date)" not in res.stdout and "0 ran" in res.stdout


def test_a_touched_or_edited_output_is_restored(proj):
    build(proj)
    first = tree_bytes(_out(proj))
    bom = _out(proj) / "bom.csv"
    bom.write_text("edited by hand\n")
    res = build(proj)
    assert "(up to date)" not in res.stdout and "0 ran" in res.stdout
    assert tree_bytes(_out(proj)) == first
    (_out(proj) / "extra.txt").write_text("x")
    assert "(up to date)" not in build(proj).stdout
    assert not (_out(proj) / "extra.txt").exists()


def test_a_lost_cache_blob_is_rebuilt(proj):
    build(proj)
    cache = proj.parent / ".occa-cache"
    blobs = sorted((cache / "cas").glob("*/*"), key=lambda p: p.stat().st_size)
    blobs[-1].unlink()
    res = build(proj)
    assert "(up to date)" not in res.stdout and "0 ran" not in res.stdout


def test_other_invocations_keep_their_own_stamp(proj, tmp_path):
    build(proj)
    res = build(proj, "--out", str(tmp_path / "elsewhere"))
    assert "(up to date)" not in res.stdout
    assert (tmp_path / "elsewhere" / "report.json").is_file()


def _record(tmp_path: Path, inputs: list[Path]) -> tuple[Path, Path, str]:
    project = tmp_path / "p.toml"
    project.write_text("x = 1\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_bytes(b"{}\n")
    cache = tmp_path / "cache"
    key = stamp.invocation(project, out, cache, False)
    stamp.record(cache, key, project, inputs, out, [], [], {"out": str(out), "files": 1, "tasks": 0}, b"{}\n")
    return project, cache, key


def test_input_files_are_part_of_the_stamp(tmp_path):
    photo = tmp_path / "film.png"
    photo.write_bytes(b"\x89PNG first")
    project, cache, key = _record(tmp_path, [photo])
    assert stamp.up_to_date(cache, key, project) is not None
    photo.write_bytes(b"\x89PNG other")
    _bump_mtime(photo)
    assert stamp.up_to_date(cache, key, project) is None
    photo.unlink()
    assert stamp.up_to_date(cache, key, project) is None


def test_code_fingerprint_follows_package_files(tmp_path, monkeypatch):
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "stage.py").write_text("A = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(stamp, "PACKAGES", ("fakepkg",))
    before = stamp.code_fingerprint()
    assert stamp.code_fingerprint() == before
    _bump_mtime(pkg / "stage.py")
    assert stamp.code_fingerprint() != before
    touched = stamp.code_fingerprint()
    (tmp_path / "newlib-1.0.dist-info").mkdir()
    assert stamp.code_fingerprint() != touched
