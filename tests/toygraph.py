"""A small task graph over the real project spec, for engine tests (importable by workers)."""

from __future__ import annotations

import os
import time
from typing import Any

from occa_build.engine.artifact import Artifact
from occa_build.engine.graph import Graph, Task


def geo(p: Any) -> Artifact:
    return Artifact(data={"r": p.topology.radius})


def coarse(p: Any) -> Artifact:
    """Rounds the separation to 100 mm: a re-run with a near value yields the same bytes."""
    return Artifact(data={"h": round(p.topology.separation / 100.0)})


def nest(p: Any, geo: Artifact) -> Artifact:
    return Artifact(data={"sheet": [p.sheet.width, p.sheet.height], "r": geo.data["r"]})


def cut(p: Any, nest: Artifact) -> Artifact:
    return Artifact(files={"cut/sheet.txt": repr(nest.data).encode()}, report={"cut": {"n": 1}})


def guide(p: Any, geo: Artifact, coarse: Artifact) -> Artifact:
    return Artifact(files={"guide/guide.txt": f"{geo.data} {coarse.data}".encode()})


def slow(p: Any, geo: Artifact) -> Artifact:
    marker = os.environ.get("TOY_STARTED")
    if marker:
        open(marker, "w").close()
    time.sleep(float(os.environ.get("TOY_SLEEP", "0")))
    return Artifact(data={"along": p.topology.along})


def counting(p: Any, geo: Artifact) -> Artifact:
    """Reports three steps of progress; the middle one falls inside the rate limit."""
    from occa_build.engine import progress

    report = progress.current()
    for k in range(3):
        report((k + 1) / 3, f"step {k + 1}")
    return Artifact(data={"steps": 3, "r": geo.data["r"]})


def sneaky(p: Any) -> Artifact:
    return Artifact(data={"w": p.sheet.width})


def graph(with_slow: bool = False, version: int = 1) -> Graph:
    tasks = [
        Task("geo", geo, 1, reads=("topology.radius",)),
        Task("coarse", coarse, 1, reads=("topology.separation",)),
        Task("nest", nest, version, reads=("sheet.width", "sheet.height"), deps=("geo",)),
        Task("cut", cut, 1, deps=("nest",)),
        Task("guide", guide, 1, deps=("geo", "coarse")),
    ]
    if with_slow:
        tasks.append(Task("slow", slow, 1, reads=("topology.along",), deps=("geo",)))
    return Graph.of(tasks)
