"""Cut files per sheet: DXF (R2010, mm, one layer per operation), SVG and PNG previews, byte-stable."""

from __future__ import annotations

import hashlib
import io
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from occa_build.fabrication.materials import Cutter, drill_mask
from occa_build.fabrication.nesting import NestResult, SheetLayout, placed_part
from occa_build.fabrication.parts import Part

DECIMALS = 4


@dataclass(frozen=True)
class Layer:
    """A DXF layer: name, exact primary true colour, matching ACI, and whether the machine runs it."""

    name: str
    rgb: tuple[int, int, int]
    aci: int
    output: bool = True


SHEET = Layer("SHEET", (255, 0, 255), 6, output=False)
ENGRAVE = Layer("ENGRAVE", (0, 0, 255), 5)
DRILL = Layer("DRILL", (0, 255, 255), 4)
CUT_INNER = Layer("CUT_INNER", (0, 255, 0), 3)
CUT_OUTER = Layer("CUT_OUTER", (255, 0, 0), 1)
LAYERS: tuple[Layer, ...] = (SHEET, ENGRAVE, DRILL, CUT_INNER, CUT_OUTER)


@dataclass(frozen=True)
class Entity:
    """One drawing primitive: 'poly' (open or closed), 'circle' (centre + radius) or 'point'."""

    layer: str
    kind: str
    points: np.ndarray
    closed: bool = False
    radius: float = 0.0
    part_id: str = ""

    def key(self) -> tuple:
        """Hashable identity used to drop duplicates."""
        return (self.layer, self.kind, self.closed, round(self.radius, DECIMALS),
                np.round(self.points, DECIMALS).tobytes())


@dataclass(frozen=True)
class SheetDrawing:
    """Everything drawn on one sheet, in cutting order (per part: engrave, drill, holes, outline)."""

    index: int
    colour: str
    width: float
    height: float
    entities: tuple[Entity, ...]
    layer_suffix: str = ""

    def layer_name(self, layer: str) -> str:
        """Layer name as written (cut layers carry the kerf suffix when contours are pre-offset)."""
        return layer + self.layer_suffix if layer.startswith("CUT") else layer


def _clean(points: np.ndarray, closed: bool) -> np.ndarray:
    """Rounded coordinates without repeated consecutive (or closing) vertices."""
    p = np.round(np.asarray(points, float).reshape(-1, 2), DECIMALS) + 0.0
    keep = np.r_[True, np.any(np.diff(p, axis=0) != 0, axis=1)]
    p = p[keep]
    if closed and len(p) > 1 and np.all(p[0] == p[-1]):
        p = p[:-1]
    return p


def _offset_outline(outline: np.ndarray, distance: float) -> np.ndarray:
    """Outline grown by distance (mitred corners), CCW."""
    from shapely import Polygon, get_coordinates, orient_polygons

    poly = orient_polygons(Polygon(outline).buffer(distance, join_style="mitre", mitre_limit=3.0))
    return get_coordinates(poly.exterior)[:-1]


def part_entities(part: Part, cutter: Cutter, kerf_offset: bool = False) -> list[Entity]:
    """Entities of one placed part: engraving, drill points, holes, then the outer contour."""
    out: list[Entity] = []
    for stroke in part.engraving:
        p = _clean(stroke, False)
        if len(p) >= 2:
            out.append(Entity(ENGRAVE.name, "poly", p, False, part_id=part.id))
    half = 0.5 * cutter.kerf if kerf_offset and cutter.kind == "laser" else 0.0
    drills = drill_mask(part, cutter)
    holes = np.asarray(part.holes, float).reshape(-1, 2)
    diam = np.asarray(part.hole_diameter, float).reshape(-1)
    for c in holes[drills]:
        out.append(Entity(DRILL.name, "point", _clean(c, False), part_id=part.id))
    for c, d in zip(holes[~drills], diam[~drills]):
        out.append(Entity(CUT_INNER.name, "circle", _clean(c, False), True, round(0.5 * d - half, DECIMALS),
                          part_id=part.id))
    outline = _offset_outline(part.outline, half) if half > 0 else part.outline
    out.append(Entity(CUT_OUTER.name, "poly", _clean(outline, True), True, part_id=part.id))
    return out


def sheet_drawing(layout: SheetLayout, parts: dict[str, Part], cutter: Cutter,
                  kerf_offset: bool = False) -> SheetDrawing:
    """Drawing of one nested sheet: sheet frame, then each part's features in placement order."""
    frame = np.array([[0.0, 0.0], [layout.width, 0.0], [layout.width, layout.height], [0.0, layout.height]])
    ents = [Entity(SHEET.name, "poly", frame, True)]
    seen: set[tuple] = set()
    for pl in layout.placements:
        for e in part_entities(placed_part(parts[pl.part_id], pl), cutter, kerf_offset):
            k = e.key()
            if k not in seen:
                seen.add(k)
                ents.append(e)
    suffix = f"_KERF{cutter.kerf:g}" if kerf_offset and cutter.kind == "laser" and cutter.kerf > 0 else ""
    return SheetDrawing(layout.index, layout.colour, layout.width, layout.height, tuple(ents), suffix)


def drawings(parts: Iterable[Part], result: NestResult, cutter: Cutter,
             kerf_offset: bool = False) -> list[SheetDrawing]:
    """One drawing per nested sheet."""
    by_id = {p.id: p for p in parts}
    return [sheet_drawing(s, by_id, cutter, kerf_offset) for s in result.sheets]


_EZDXF_LOCK = threading.Lock()


def document(drawing: SheetDrawing) -> Any:
    """An empty ezdxf document for the sheet: R2010 in mm, one layer per operation."""
    import ezdxf

    doc = ezdxf.new("R2010", setup=False)
    doc.units = ezdxf.units.MM
    doc.header["$MEASUREMENT"] = 1
    doc.header["$INSUNITS"] = 4
    for layer in LAYERS:
        lay = doc.layers.add(drawing.layer_name(layer.name), color=layer.aci)
        lay.rgb = layer.rgb
        if not layer.output:
            lay.dxf.plot = 0
    return doc


def _dxf_text(drawing: SheetDrawing) -> str:
    """Build and serialise the DXF document (call with fixed metadata switched on). ezdxf makes the
    document around an empty model space; the entities are written as ezdxf writes them (see
    ``entities_dxf``), with the handles it would give them, so the bytes are ezdxf's own."""
    doc = document(drawing)
    first = int(str(doc.entitydb.handles), 16)
    body = entities_dxf(drawing, first, doc.modelspace().layout_key)
    doc.entitydb.handles.reset(f"{first + len(drawing.entities):X}")
    _register_classes_in_order(doc)
    stream = io.StringIO()
    doc.write(stream)
    text = stream.getvalue()
    at = text.index(_ENTITIES) + len(_ENTITIES)
    return text[:at] + body + text[at:]


_ENTITIES = "  0\nSECTION\n  2\nENTITIES\n"
_DXF_TYPE = {"poly": "LWPOLYLINE", "circle": "CIRCLE", "point": "POINT"}


def entities_dxf(drawing: SheetDrawing, first_handle: int, owner: str) -> str:
    """The drawing's entities as DXF R2010 tags, byte for byte as ezdxf exports them: handles from
    ``first_handle`` on in drawing order, owned by the block record ``owner`` (the model space)."""
    out = []
    for h, e in enumerate(drawing.entities, start=first_handle):
        layer = drawing.layer_name(e.layer)
        out.append(f"  0\n{_DXF_TYPE[e.kind]}\n  5\n{h:X}\n330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n")
        xy = np.asarray(e.points, np.float64).reshape(-1, 2).tolist()
        if e.kind == "poly":
            out.append(f"100\nAcDbPolyline\n 90\n{len(xy)}\n 70\n{int(e.closed)}\n")
            out.append(" 10\n%r\n 20\n%r\n" * len(xy) % tuple(v for p in xy for v in p))
        elif e.kind == "circle":
            out.append(f"100\nAcDbCircle\n 10\n{xy[0][0]!r}\n 20\n{xy[0][1]!r}\n 30\n0.0\n 40\n{float(e.radius)!r}\n")
        else:
            out.append(f"100\nAcDbPoint\n 10\n{xy[0][0]!r}\n 20\n{xy[0][1]!r}\n 30\n0.0\n")
    return "".join(out)


def _register_classes_in_order(doc: object) -> None:
    """Register the CLASSES ezdxf adds on write, in sorted order (it iterates a set, whose order
    follows PYTHONHASHSEED), so the CLASSES section is the same in every process."""
    from ezdxf.sections.classes import REQ_R2004, REQUIRED_CLASSES

    for name in REQUIRED_CLASSES.get(doc.dxfversion, REQ_R2004):
        doc.classes.add_class(name)
    for name in sorted(doc.entitydb.dxf_types_in_use()):
        doc.classes.add_class(name)


def dxf_bytes(drawing: SheetDrawing) -> bytes:
    """The sheet as DXF R2010 in mm; fixed dates and content-derived GUIDs, so identical runs give identical bytes."""
    import ezdxf
    from ezdxf.document import CONST_GUID

    with _EZDXF_LOCK:
        saved = ezdxf.options.write_fixed_meta_data_for_testing
        ezdxf.options.write_fixed_meta_data_for_testing = True
        try:
            text = _dxf_text(drawing)
        finally:
            ezdxf.options.write_fixed_meta_data_for_testing = saved
    guid = "{" + str(uuid.UUID(bytes=hashlib.sha256(text.encode()).digest()[:16])).upper() + "}"
    return text.replace(CONST_GUID, guid).encode("utf-8")


def _fmt(x: float) -> str:
    """Compact fixed-precision number for SVG."""
    s = f"{x:.{DECIMALS}f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def svg_text(drawing: SheetDrawing) -> str:
    """The sheet as SVG in mm (y up like the DXF), one group per layer, hairline strokes."""
    w, h = drawing.width, drawing.height
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<svg xmlns="http://www.w3.org/2000/svg" width="{_fmt(w)}mm" height="{_fmt(h)}mm" '
             f'viewBox="0 0 {_fmt(w)} {_fmt(h)}">',
             f'<g transform="matrix(1 0 0 -1 0 {_fmt(h)})" fill="none" stroke-width="0.1">']
    for layer in LAYERS:
        ents = [e for e in drawing.entities if e.layer == layer.name]
        if not ents:
            continue
        r, g, b = layer.rgb
        lines.append(f'<g id="{drawing.layer_name(layer.name)}" stroke="#{r:02x}{g:02x}{b:02x}">')
        for e in ents:
            if e.kind == "circle":
                x, y = e.points[0]
                lines.append(f'<circle cx="{_fmt(x)}" cy="{_fmt(y)}" r="{_fmt(e.radius)}"/>')
            elif e.kind == "point":
                x, y = e.points[0]
                lines.append(f'<circle cx="{_fmt(x)}" cy="{_fmt(y)}" r="0.5" fill="#{r:02x}{g:02x}{b:02x}"/>')
            else:
                pts = " ".join(f"{_fmt(x)},{_fmt(y)}" for x, y in e.points)
                tag = "polygon" if e.closed else "polyline"
                lines.append(f'<{tag} points="{pts}"/>')
        lines.append("</g>")
    lines += ["</g>", "</svg>", ""]
    return "\n".join(lines)


def png_bytes(drawing: SheetDrawing, px_per_mm: float = 0.5) -> bytes:
    """A preview PNG: parts filled light grey, features in their layer colours, white background."""
    from occa_build.opencv import cv2

    w = max(1, int(round(drawing.width * px_per_mm)))
    h = max(1, int(round(drawing.height * px_per_mm)))
    img = np.full((h, w, 3), 255, np.uint8)
    shift = 4

    def pix(p: np.ndarray) -> np.ndarray:
        q = np.c_[p[:, 0] * px_per_mm, (drawing.height - p[:, 1]) * px_per_mm]
        return np.round(q * (1 << shift)).astype(np.int32)

    bgr = {layer.name: layer.rgb[::-1] for layer in LAYERS}
    outers = [pix(e.points) for e in drawing.entities if e.layer == CUT_OUTER.name]
    if outers:
        cv2.fillPoly(img, outers, (225, 225, 225), cv2.LINE_8, shift)
    for e in drawing.entities:
        col = bgr[e.layer]
        if e.kind == "poly":
            cv2.polylines(img, [pix(e.points)], e.closed, col, 1, cv2.LINE_AA, shift)
        else:
            c = pix(e.points)[0]
            rad = max(1, int(round((e.radius or 0.5) * px_per_mm * (1 << shift))))
            cv2.circle(img, (int(c[0]), int(c[1])), rad, col, 1, cv2.LINE_AA, shift)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 6])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def sheet_name(drawing: SheetDrawing) -> str:
    """File stem of a sheet, e.g. 'sheet-03-inner'."""
    return f"sheet-{drawing.index + 1:02d}-{drawing.colour}"


def write_cut_files(parts: Sequence[Part], result: NestResult, cutter: Cutter, folder: Path | str,
                    formats: Sequence[str] = ("dxf", "svg", "png"), kerf_offset: bool = False,
                    px_per_mm: float = 0.5) -> list[Path]:
    """Write <folder>/sheet-NN-<colour>.{dxf,svg,png}; returns the paths written, sorted."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for d in drawings(parts, result, cutter, kerf_offset):
        stem = folder / sheet_name(d)
        if "dxf" in formats:
            written.append(_write(stem.with_suffix(".dxf"), dxf_bytes(d)))
        if "svg" in formats:
            written.append(_write(stem.with_suffix(".svg"), svg_text(d).encode("utf-8")))
        if "png" in formats:
            written.append(_write(stem.with_suffix(".png"), png_bytes(d, px_per_mm)))
    return sorted(written)


def _write(path: Path, data: bytes) -> Path:
    """Write bytes via a temporary file and rename, so no half-written file survives."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return path
