"""Convergence SVG and displacement colours are deterministic and well formed."""

import xml.etree.ElementTree as ET

import numpy as np

from occa_build.geometry.plots import convergence_svg, displacement_colors


def test_convergence_svg_is_deterministic_and_parses():
    res = [1.3, 0.3, 1e-2, 1e-5, 1e-8]
    a = convergence_svg(res, tol=1e-6)
    assert a == convergence_svg(list(res), tol=1e-6)
    root = ET.fromstring(a)
    line = [e for e in root if e.tag.endswith("polyline")][0]
    assert len(line.get("points").split()) == len(res)


def test_displacement_colors():
    c = displacement_colors(np.array([0.0, 0.5, 1.0, 0.2]), fixed=np.array([True, False, False, False]))
    assert c.dtype == np.uint8 and c.shape == (4, 4)
    assert tuple(c[0]) == (40, 160, 70, 255)
    assert tuple(c[2]) == (255, 0, 0, 255)  # most displaced: red
    assert c[1, 1] > c[2, 1] and c[3, 1] > c[1, 1]  # greener (yellower) when moved less
