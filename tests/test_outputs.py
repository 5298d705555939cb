"""The build folder is replaced atomically: old or new, never a mix, never a temp folder left."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from occa_build.engine import outputs
from occa_build.engine.outputs import NotABuildFolder, write_tree


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def leftovers(out: Path) -> list[Path]:
    return [p for p in out.parent.glob(f".{out.name}.*") if p.is_dir()]


def test_new_tree_replaces_old_exactly(tmp_path):
    out = tmp_path / "build" / "p"
    write_tree(out, {"report.json": b"1", "cut/a.dxf": b"a", "gone.txt": b"x"})
    write_tree(out, {"report.json": b"2", "cut/a.dxf": b"b"})
    assert snapshot(out) == {"report.json": b"2", "cut/a.dxf": b"b"}
    assert leftovers(out) == []


@pytest.mark.parametrize("exc", [OSError("disk full"), KeyboardInterrupt()])
def test_failure_mid_write_keeps_the_old_tree(tmp_path, monkeypatch, exc):
    out = tmp_path / "p"
    write_tree(out, {"report.json": b"old", "model/a.obj": b"old"})
    real = Path.write_bytes
    calls = {"n": 0}

    def failing(self, data):
        calls["n"] += 1
        if calls["n"] == 2:
            raise exc
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", failing)
    with pytest.raises(type(exc)):
        write_tree(out, {"report.json": b"new", "model/a.obj": b"new", "model/b.obj": b"new"})
    monkeypatch.undo()
    assert snapshot(out) == {"report.json": b"old", "model/a.obj": b"old"}
    assert leftovers(out) == []


def test_swap_without_renameat2_falls_back(tmp_path, monkeypatch):
    monkeypatch.setattr(outputs, "_exchange", lambda a, b: False)
    out = tmp_path / "p"
    write_tree(out, {"report.json": b"1"})
    write_tree(out, {"report.json": b"2"})
    assert snapshot(out) == {"report.json": b"2"} and leftovers(out) == []


def test_stale_temp_folders_of_dead_builds_are_removed(tmp_path):
    out = tmp_path / "p"
    dead = tmp_path / f".p.new-{2**22 + 12345}-deadbeef"
    dead.mkdir()
    (dead / "half.txt").write_text("half")
    alive = tmp_path / f".p.new-{os.getpid()}-cafecafe"
    alive.mkdir()
    write_tree(out, {"report.json": b"1"})
    assert not dead.exists() and alive.exists()


def test_never_replaces_a_foreign_folder(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(NotABuildFolder):
        write_tree(tmp_path / "mine", {"report.json": b"1"})
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
