"""The printable assembly guide: jinja2 templates -> HTML, WeasyPrint -> PDF, both as bytes.

The PDF is three documents joined with pypdf: the main part (cover to suspension, pages 1..n),
appendix A (bill of materials, A-1..) and appendix B (cut sheets, B-1..). Only the appendices
need the nested sheets, so the main part renders while the parts are nested, and a new sheet
size re-renders only the appendices.

Same inputs give the same bytes: no clocks, no paths, fonts subset under a fixed
SOURCE_DATE_EPOCH, PDF dates from ``GuideInfo.epoch``, no random file identifier. External
resources are refused (only ``data:`` URIs load), so sheet SVGs cannot pull in local files.
"""

from __future__ import annotations

import functools
import hashlib
import io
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

from occa_build.assembly.context import appendix_context, default_bom, guide_context
from occa_build.assembly.groups import Grouping
from occa_build.assembly.kit import BomRow, Kit
from occa_build.assembly.pdflayers import drawer, lift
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


@functools.lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    """Templates from the ``occa_build.templates`` package, autoescaped, undefined names fatal."""
    root = resources.files("occa_build.templates")

    def load(name: str) -> str | None:
        f = root.joinpath(name)
        return f.read_text(encoding="utf-8") if f.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), autoescape=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True)


PREFIX = {"main": "", "bom": "A-", "sheets": "B-"}  # page numbers of each part: 7, A-2, B-1


def css_string(text: str) -> str:
    """``text`` as a CSS string literal: every character but letters, digits and spaces escaped."""
    return '"' + "".join(c if c.isascii() and (c.isalnum() or c == " ") else f"\\{ord(c):x} " for c in text) + '"'


def _render(ctx: dict, paper: str, parts: Sequence[str], head: bool = True, foot: bool = True,
            links: bool = False) -> bytes:
    """The sections of ``parts``, framed as a whole document by ``head`` and ``foot``. A part alone
    numbers its pages with its prefix; appendix entries in the contents link only with ``links``
    (a part rendered alone has no appendix to link to)."""
    env = _environment()
    css = Markup(env.get_template("guide.css").render(
        paper=paper, margin=MARGIN_MM, running=Markup(css_string(ctx["title"])),
        prefix=PREFIX[parts[0]] if len(parts) == 1 else "", cover=parts[0] == "main"))
    return env.get_template("guide.html.j2").render(css=css, parts=tuple(parts), head=head, foot=foot, links=links,
                                                    **ctx).encode("utf-8")


def main_documents(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None,
                   info: GuideInfo = GuideInfo()) -> tuple[bytes, bytes]:
    """The main part (cover to suspension; no nesting needed): its HTML for the PDF, and its sections
    opening the HTML file (``appendix_documents`` gives the sections that close it)."""
    ctx = guide_context(kit, grouping, plan, suspension, info, info.content_mm())
    return _render(ctx, info.paper, ["main"]), _render(ctx, info.paper, ["main"], foot=False, links=True)


def appendix_documents(grouping: Grouping, info: GuideInfo, bom: Sequence[BomRow],
                       sheets: Sequence[bytes] = ()) -> tuple[bytes, bytes, bytes]:
    """Appendix A (bill of materials) and B (sheet thumbnails) as HTML for their PDFs, and both as
    the sections that close the HTML file."""
    ctx = appendix_context(grouping, info, tuple(bom), tuple(bytes(s) for s in sheets))
    return (_render(ctx, info.paper, ["bom"]), _render(ctx, info.paper, ["sheets"]),
            _render(ctx, info.paper, ["bom", "sheets"], head=False))


def guide_html(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None,
               info: GuideInfo = GuideInfo(), bom: Sequence[BomRow] | None = None,
               sheets: Sequence[bytes] = ()) -> bytes:
    """The whole guide as one HTML file: every part, contents linked to the appendices."""
    rows = default_bom(kit) if bom is None else bom
    return main_documents(kit, grouping, plan, suspension, info)[1] + appendix_documents(grouping, info, rows, sheets)[2]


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
    """Render HTML to PDF bytes with WeasyPrint, the diagrams' polygons written as PDF operators
    (``pdflayers``); also each page's section label."""
    import weasyprint
    from weasyprint.urls import URLFetcher

    stamp = datetime.fromtimestamp(int(epoch), timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lifted, layers = lift(html)
    with _source_date(epoch):
        doc = weasyprint.HTML(string=lifted.decode("utf-8"), base_url=None,
                              url_fetcher=URLFetcher(allowed_protocols=("data",))).render()
        doc.metadata.created = doc.metadata.modified = stamp
        ident = hashlib.sha256(html).hexdigest()[:32].encode()
        pdf = doc.write_pdf(pdf_identifier=ident, finisher=drawer(layers))
    order = _section_order(html)
    return pdf, page_sections([list(p.anchors) for p in doc.pages], order)


def _section_order(html: bytes) -> list[str]:
    """Section ids in document order (every ``<section id=...>``)."""
    return [m.decode() for m in re.findall(rb'<section[^>]* id="([^"]+)"', html)]


def join_pdfs(parts: Sequence[tuple[bytes, str]]) -> bytes:
    """PDFs one after another as one file (pypdf), each part's pages labelled with its prefix (7, A-2,
    B-1), outlines kept, the first part's metadata; no clock and no random file identifier."""
    import pypdf

    writer = pypdf.PdfWriter()
    start = 0
    for pdf, prefix in parts:
        reader = pypdf.PdfReader(io.BytesIO(pdf))
        writer.append(reader)
        n = len(reader.pages)
        writer.set_page_label(start, start + n - 1, style="/D", prefix=prefix or None)
        start += n
    writer.add_metadata(dict(pypdf.PdfReader(io.BytesIO(parts[0][0])).metadata or {}))
    buf = io.BytesIO()
    writer.write(buf)
    return buf.getvalue()


def assemble(html: bytes, parts: Sequence[tuple[bytes, tuple[str, ...], str]]) -> Guide:
    """The guide from its HTML file and its parts' PDFs as rendered by ``guide_pdf`` (with prefixes)."""
    return Guide(html, join_pdfs([(pdf, prefix) for pdf, _, prefix in parts]),
                 tuple(label for _, labels, _ in parts for label in labels))


def render_guide(kit: Kit, grouping: Grouping, plan: Plan, suspension: Suspension | None,
                 info: GuideInfo = GuideInfo(), bom: Sequence[BomRow] | None = None,
                 sheets: Sequence[bytes] = ()) -> Guide:
    """HTML and PDF of the assembly guide: the main part and both appendices rendered apart, joined."""
    main, opening = main_documents(kit, grouping, plan, suspension, info)
    bom_doc, sheets_doc, closing = appendix_documents(grouping, info, default_bom(kit) if bom is None else bom,
                                                      sheets)
    docs = ((main, PREFIX["main"]), (bom_doc, PREFIX["bom"]), (sheets_doc, PREFIX["sheets"]))
    return assemble(opening + closing, [(*guide_pdf(doc, info.epoch), prefix) for doc, prefix in docs])
