"""Part tags: short, unique, human-readable IDs in strip order (``B-07``, ``W-112``, ``W-031a``).

Numbers are 1-based within a colour, zero-padded to the width of that colour's count, in the
deterministic strip order of ``extract_strips`` (height of the strip's centroid, then angle).
Segments of a split strip get letters a, b, c ... from end ``a`` to end ``b``.
"""

from __future__ import annotations

from occa_build.errors import UserError
from occa_build.fabrication.font import supported
from occa_build.fabrication.strips import StripSet


def strip_tags(strips: StripSet, inner_prefix: str = "B", outer_prefix: str = "W") -> tuple[str, ...]:
    """One tag per strip, in strip order."""
    for p in (inner_prefix, outer_prefix):
        if not p or not p.isalpha() or not supported(p):
            raise UserError(f"tag prefix {p!r} must be 1-3 letters A-Z")
    if inner_prefix.upper() == outer_prefix.upper():
        raise UserError(f"tags.inner_prefix and tags.outer_prefix must differ, both are {inner_prefix!r}")
    n_in = strips.n_inner
    n_out = len(strips.strips) - n_in
    w_in, w_out = len(str(max(n_in, 1))), len(str(max(n_out, 1)))
    return tuple(
        f"{inner_prefix.upper()}-{i + 1:0{w_in}d}" if i < n_in else f"{outer_prefix.upper()}-{i - n_in + 1:0{w_out}d}"
        for i in range(len(strips.strips))
    )


def part_tag(strip_tag: str, letter: str) -> str:
    """Tag of one segment of a strip (``letter`` empty for a whole strip)."""
    return strip_tag + letter


def tag_number(tag: str) -> str:
    """The tag without its colour prefix: ``W-031a`` -> ``031a`` (what hole labels show)."""
    return tag.split("-", 1)[-1]
