"""The guide's sheet thumbnails, read back with an independent XML parser."""

import re
import xml.etree.ElementTree as ET

import numpy as np

from occa_build.fabrication.parts import Part
from occa_build.fabrication.previews import sheet_thumbnail_svg

NS = "{http://www.w3.org/2000/svg}"


def _part(pid: str, outline) -> Part:
    return Part(pid, "outer", np.asarray(outline, float), np.zeros((0, 2)), np.zeros(0), np.zeros(0, int), ())


def test_thumbnail_has_every_outline_and_one_label_per_part():
    a = _part("W-01", [[10, 10], [310, 10], [310, 60], [10, 60]])
    b = _part("A&B<1>", [[100, 200], [150, 900], [120, 900.04]])
    root = ET.fromstring(sheet_thumbnail_svg(1000, 1600, "outer", [a, b]))
    assert root.get("viewBox") == "0 0 1000 1600"
    paths = root.findall(f".//{NS}path")
    assert len(paths) == 1
    rings = [np.array(re.findall(r"(-?[\d.]+) (-?[\d.]+)", sub), float) for sub in paths[0].get("d").split("M")[1:]]
    assert len(rings) == 2
    for ring, part in zip(rings, (a, b)):
        assert ring.shape == part.outline.shape
        assert np.abs(ring - part.outline).max() <= 0.05 + 1e-9
    labels = [t.text for t in root.iter(f"{NS}text")]
    assert labels == ["W-01", "A&B<1>"]
    # the horizontal part's label is upright, the near-vertical one turned along it
    turns = [float(re.search(r"rotate\((-?[\d.]+)\)", t.get("transform")).group(1)) for t in root.iter(f"{NS}text")]
    assert abs(turns[0]) < 1e-6 and 80 < abs(turns[1]) <= 90
