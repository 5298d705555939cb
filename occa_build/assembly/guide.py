"""The printable assembly guide: jinja2 templates -> HTML, WeasyPrint -> PDF, both as bytes.

Same inputs give the same bytes: no clocks, no paths, fonts subset under a fixed
SOURCE_DATE_EPOCH, PDF dates from ``GuideInfo.epoch`` and the file identifier from the HTML
hash. External resources are refused (only ``data:`` URIs load), so sheet SVGs cannot pull
in local files.
"""

from __future__ import annotations

import hashlib
import os
import re
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import resources

import jinja2
from markupsafe import Markup

from occa_build.assembly.context import guide_context
from occa_build.assembly.groups import Grouping
from occa_build.assembly.kit import BomRow, Kit
from occa_build.assembly.sequence import Plan
from occa_build.assembly.suspension import Suspension

PAPER_MM = {"A4": (210.0, 297.0), "A3": (297.0, 420.0)}
MARGIN_MM = (18.0, 15.0)
_ENV_LOCK = threading.Lock()


@dataclass(frozen=True)
class GuideInfo:
    """What the guide prints besides the kit; the comment after each field is its project-file key."""

    name: str = "project"  # project.name
    title: str = ""  # project.title
    author: str = ""  # project.author
    paper: str = "A4"  # assembly.paper
    spares: float = 0.1  # rivets.spares
    rivet_diameter: float = 4.1  # rivets.diameter
    thickness: float = 3.0  # material.thickness
    material: str = "PVC"  # material.name
    inner_colour: str = "black"  # material.inner_colour
    outer_colour: str = "white"  # material.outer_colour
    version: str = ""  # build identifier printed on the cover (e.g. spec hash)
    prep_rivets: int = 0  # rivets closing ring tabs and joining splices, set while preparing the parts
    epoch: int = 0  # PDF creation date, seconds since 1970 (SOURCE_DATE_EPOCH)

    def content_mm(self) -> tuple[float, float]:
        """Width and height inside the page margins."""
        if self.paper not in PAPER_MM:
            raise ValueError(f"paper must be one of {sorted(PAPER_MM)}, got {self.paper!r}")
        w, h = PAPER_MM[self.paper]
        return w - 2 * MARGIN_MM[1], h - 2 * MARGIN_MM[0]


@dataclass(frozen=True)
class Guide:
    """The guide as bytes, and which section each PDF page belongs to (its first anchor)."""

    html: bytes
    pdf: bytes
    pages: tuple[str, ...]


def _environment() -> jinja2.Environment:
    """Templates from the ``occa_build.templates`` package, autoescaped, undefined names fatal."""
    root = resources.files("occa_build.templates")

    def load(name: str) -> str | None:
        f = root.joinpath(name)
        return f.read_text(encoding="utf-8") if f.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), autoescape=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True)


def guide_html(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None,
               info: GuideInfo = GuideInfo(), bom: Sequence[BomRow] | None = None,
               sheets: Sequence[bytes] = ()) -> bytes:
    """The guide as one self-contained HTML document (inline SVG, inline CSS).

    ``bom`` defaults to one row per strip; ``sheets`` are SVG files of the nested sheets.
    """
    ctx = guide_context(kit, grouping, plan, suspension, info, info.content_mm(),
                        None if bom is None else tuple(bom), tuple(bytes(s) for s in sheets))
    env = _environment()
    css = Markup(env.get_template("guide.css").render(paper=info.paper, margin=MARGIN_MM))
    return env.get_template("guide.html.j2").render(css=css, **ctx).encode("utf-8")


@contextmanager
def _source_date(epoch: int) -> Iterator[None]:
    """SOURCE_DATE_EPOCH set while fonts are subset (fontTools stamps font heads with it)."""
    with _ENV_LOCK:
        old = os.environ.get("SOURCE_DATE_EPOCH")
        os.environ["SOURCE_DATE_EPOCH"] = str(int(epoch))
        try:
            yield
        finally:
            if old is None:
                del os.environ["SOURCE_DATE_EPOCH"]
            else:
                os.environ["SOURCE_DATE_EPOCH"] = old


def page_sections(anchor_pages: list[list[str]], order: list[str]) -> tuple[str, ...]:
    """Label each page with its first section anchor in document order, else the previous label."""
    rank = {a: i for i, a in enumerate(order)}
    out, last = [], ""
    for anchors in anchor_pages:
        known = sorted((a for a in anchors if a in rank), key=rank.__getitem__)
        last = known[0] if known else last
        out.append(last)
    return tuple(out)


def guide_pdf(html: bytes, epoch: int = 0) -> tuple[bytes, tuple[str, ...]]:
    """Render HTML to PDF bytes with WeasyPrint; also each page's section label."""
    import weasyprint
    from weasyprint.urls import URLFetcher

    stamp = datetime.fromtimestamp(int(epoch), timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    with _source_date(epoch):
        doc = weasyprint.HTML(string=html.decode("utf-8"), base_url=None,
                              url_fetcher=URLFetcher(allowed_protocols=("data",))).render()
        doc.metadata.created = doc.metadata.modified = stamp
        ident = hashlib.sha256(html).hexdigest()[:32].encode()
        pdf = doc.write_pdf(pdf_identifier=ident)
    order = _section_order(html)
    return pdf, page_sections([list(p.anchors) for p in doc.pages], order)


def _section_order(html: bytes) -> list[str]:
    """Section ids in document order (every ``<section id=...>``)."""
    return [m.decode() for m in re.findall(rb'<section[^>]* id="([^"]+)"', html)]


def render_guide(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None,
                 info: GuideInfo = GuideInfo(), bom: Sequence[BomRow] | None = None,
                 sheets: Sequence[bytes] = ()) -> Guide:
    """HTML and PDF of the assembly guide."""
    html = guide_html(kit, grouping, plan, suspension, info, bom, sheets)
    pdf, pages = guide_pdf(html, info.epoch)
    return Guide(html, pdf, pages)

