"""The one place where stage functions become cached tasks.

Each task names the spec fields it reads, its upstream tasks, the libraries whose versions can
change its bytes, and an explicit code version: bump ``version`` whenever the task's output for
the same inputs would change.
"""

from __future__ import annotations

from typing import Any

from occa_build.engine.artifact import Artifact
from occa_build.engine.graph import Graph, Task
from occa_build.errors import UserError

_CURVE_ARRAYS = ("vertices", "centre", "normal", "points", "corners")


def base_artifact(base: Any, data: dict[str, Any] | None = None, report: dict[str, Any] | None = None) -> Artifact:
    """A Base (mesh + exact boundary curves) as arrays."""
    mesh = base.mesh
    arrays = {"vertices": mesh.vertices, "faces": mesh.faces, "fixed": mesh.fixed}
    curves = []
    for i, c in enumerate(base.curves):
        curves.append({"kind": c.kind, "radius": c.radius})
        arrays.update({f"curve{i}.{name}": getattr(c, name) for name in _CURVE_ARRAYS})
    return Artifact(data={**(data or {}), "curves": curves}, arrays=arrays, report=report or {})


def base_of(artifact: Artifact) -> Any:
    from occa_build.geometry.curves import Base, BoundaryCurve
    from occa_build.geometry.quadmesh import QuadMesh

    a = artifact.arrays
    curves = tuple(
        BoundaryCurve(c["kind"], radius=c["radius"], **{n: a[f"curve{i}.{n}"] for n in _CURVE_ARRAYS})
        for i, c in enumerate(artifact.data["curves"])
    )
    return Base(QuadMesh(a["vertices"], a["faces"], a["fixed"]), curves)


def board_spec(board: Any) -> Any:
    from occa_build.capture import BoardSpec

    return BoardSpec(board.squares_x, board.squares_y, board.square, board.marker, board.dictionary)


def nominal_rings(rings: Any) -> list[Any]:
    from occa_build.capture import NominalRing

    return [NominalRing(r.radius, tuple(r.centre), tuple(r.normal), r.plane_known, r.wire) for r in rings]


def capture(p: Any, files: dict[str, bytes]) -> Artifact:
    """Boundary rings measured from photos of the rig (empty when the topology names none)."""
    photos = getattr(p.topology, "rings_from", None)
    if not photos:
        return Artifact(data={"rings": []})
    from pathlib import PurePosixPath

    from occa_build.capture import CaptureError, capture as run_capture, load_calibration, rings_toml

    c = p.capture
    try:
        calib = load_calibration(files[c.calibration].decode("utf-8"), c.calibration) if c.calibration else None
        result = run_capture([(name, files[name]) for name in photos], board_spec(c.board),
                             nominal_rings(c.rings), calib, p.limits.max_image_pixels, c.check_film)
    except CaptureError as exc:
        raise UserError(f"capture: {exc}") from None
    out = {f"capture/{PurePosixPath(f.name).stem}-overlay.png": f.overlay_png for f in result.frames}
    out["capture/rings.toml"] = rings_toml(result, frame="rig").encode("utf-8")
    summary = result.to_dict()
    return Artifact(data={"rings": summary["rings"], "film": summary.get("film")}, files=out,
                    report={"capture": summary})


def _measured_catenoid(t: Any, rings: list[dict[str, Any]]) -> Any:
    """Coaxial rings at their measured heights along their mean axis, radii as measured."""
    import numpy as np

    from occa_build.geometry import topologies

    axis = np.mean([r["normal"] for r in rings], axis=0)
    axis /= np.linalg.norm(axis)
    heights = np.array([np.dot(r["centre"], axis) for r in rings])
    order = np.argsort(heights, kind="stable")
    z = heights[order] - heights[order].mean()
    return topologies.coaxial_rings([(float(z[i]), float(rings[k]["radius"])) for i, k in enumerate(order)],
                                    t.around, t.along)


def _topology(t: Any, files: dict[str, bytes], rings: list[dict[str, Any]]) -> Any:
    from occa_build.geometry import pipes, topologies

    if t.kind == "catenoid":
        if rings or t.rings:
            return _measured_catenoid(t, rings or [r.model_dump() for r in t.rings])
        return topologies.catenoid(t.radius, t.separation, t.around, t.along)
    if t.kind == "four-leg-node":
        return topologies.four_leg_node(t.size, t.outer_scale, t.inner_scale, t.boundary)
    if t.kind == "six-leg-node":
        return topologies.six_leg_node(t.size, t.outer_scale, t.inner_scale, t.boundary)
    if t.kind == "pipe-network":
        import numpy as np

        return pipes.pipe_network(np.asarray(t.nodes, float), [tuple(b) for b in t.branches],
                                  t.radius, t.sides, t.segments, hoops=t.hoops)
    if t.kind == "occa":
        nodes, branches = topologies.occa_network(t.side, t.leg)
        return pipes.pipe_network(nodes, branches, t.radius, t.sides, t.segments, hoops=t.hoops)
    if t.kind == "gyroid":
        return topologies.gyroid(t.cell, t.radius, t.cells, t.sides, t.segments, t.hoops)
    if t.kind == "mesh":
        data = files[t.path]
        if len(data) > t.max_bytes:
            raise UserError(f"topology.path: {t.path} is {len(data):,} bytes, over topology.max_bytes")
        return topologies.from_obj(data)
    raise UserError(f"topology.kind: {t.kind!r} is not implemented")  # pragma: no cover


def base_mesh(p: Any, capture: Artifact, files: dict[str, bytes]) -> Artifact:
    """The topology's base quad mesh, boundary vertices fixed, boundary curves exact."""
    from occa_build.geometry import quadmesh

    try:
        base = _topology(p.topology, files, capture.data["rings"])
    except ValueError as exc:
        raise UserError(f"topology: {exc}") from None
    mesh = base.mesh
    if mesh.n_faces > p.limits.max_faces:
        raise UserError(f"topology: {mesh.n_faces:,} quads, over limits.max_faces = {p.limits.max_faces:,}")
    report = {"base": {"vertices": mesh.n_vertices, "quads": mesh.n_faces,
                       "boundary_loops": len(quadmesh.boundary_loops(mesh.faces))}}
    return base_artifact(base, report=report)


def subdivided(p: Any, base_mesh: Artifact) -> Artifact:
    """The base mesh after the project's subdivision steps (face budget checked first)."""
    import numpy as np

    from occa_build.geometry import quadmesh, subdivision

    base = base_of(base_mesh)
    steps = [s.replace("-", "_") for s in p.subdivision.steps]
    try:
        out = subdivision.subdivide(base, steps, max_faces=p.limits.max_faces)
    except ValueError as exc:
        raise UserError(f"subdivision.steps: {exc}") from None
    mesh = out.mesh
    val = quadmesh.valence(mesh.faces, mesh.n_vertices)
    interior = ~quadmesh.boundary_vertices(mesh.faces, mesh.n_vertices)
    report = {"subdivision": {
        "steps": list(p.subdivision.steps),
        "vertices": mesh.n_vertices,
        "quads": mesh.n_faces,
        "euler_characteristic": quadmesh.euler_characteristic(mesh.faces, mesh.n_vertices),
        "odd_valence_vertices": int(np.count_nonzero(val[interior] % 2)),
    }}
    return base_artifact(out, report=report)


def relaxed(p: Any, subdivided: Artifact) -> Artifact:
    """Form-finding: the minimal surface (or springs, or nothing) with the boundary fixed."""
    import numpy as np

    from occa_build.geometry import relax

    mesh = base_of(subdivided).mesh
    r = p.relax
    if r.method == "none":
        return Artifact(arrays={"vertices": mesh.vertices, "displacement": np.zeros(mesh.n_vertices)},
                        data={"residuals": []}, report={"relax": {"method": "none"}})
    try:
        if r.method == "springs":
            x, info = relax.relax_springs(mesh)
        else:
            start = mesh.with_vertices(relax.relax_springs(mesh)[0]) if r.start == "springs" else mesh
            x, info = relax.relax_minimal(start, tol=r.tolerance, max_iterations=r.max_iterations,
                                          tangential_weight=r.tangential)
    except ValueError as exc:  # SurfaceCollapseError included: its message says what to change
        raise UserError(f"relax: {exc}") from None
    summary = info.summary()
    displacement = np.linalg.norm(x - mesh.vertices, axis=1)
    summary["max_displacement"] = float(displacement.max(initial=0.0))
    summary["start"] = r.start if r.method == "minimal" else "input"
    if r.method == "minimal" and not info.converged:
        summary["warning"] = (f"not converged after {info.iterations} iterations: max |H|·L "
                              f"{info.max_curvature:.3g} > relax.tolerance {r.tolerance:g}")
    return Artifact(arrays={"vertices": x, "displacement": displacement},
                    data={"residuals": list(info.residuals)}, report={"relax": summary})


def model(p: Any, subdivided: Artifact, relaxed: Artifact) -> Artifact:
    """model/surface.obj (quads, exact coordinates), surface.glb coloured by displacement, convergence plot."""
    from occa_build.geometry import meshio, plots, quadmesh

    base = base_of(subdivided)
    mesh = base.mesh.with_vertices(relaxed.arrays["vertices"])
    files: dict[str, bytes] = {}
    if p.outputs.model:
        colours = plots.displacement_colors(relaxed.arrays["displacement"], mesh.fixed)
        files["model/surface.obj"] = meshio.obj_bytes(mesh)
        files["model/surface.glb"] = meshio.glb_bytes(mesh, vertex_colors=colours)
        files["model/convergence.svg"] = plots.convergence_svg(relaxed.data["residuals"], p.relax.tolerance)
    report = {"model": {
        "vertices": mesh.n_vertices,
        "quads": mesh.n_faces,
        "euler_characteristic": quadmesh.euler_characteristic(mesh.faces, mesh.n_vertices),
        "boundary_loops": len(quadmesh.boundary_loops(mesh.faces)),
    }}
    return Artifact(files=files, report=report)


def film_check(p: Any, capture: Artifact, relaxed: Artifact) -> Artifact:
    """The film's neck measured in the photos beside the relaxed surface's neck."""
    import numpy as np

    film = capture.data.get("film")
    if not film:
        return Artifact()
    x = relaxed.arrays["vertices"]
    relaxed_neck = float(np.hypot(x[:, 0], x[:, 1]).min())
    measured = film.get("neck_radius")
    report = {"film_check": {
        "measured_neck_mm": measured, "measured_sigma_mm": film.get("neck_sigma"),
        "catenoid_neck_mm": film.get("expected_neck"), "relaxed_neck_mm": round(relaxed_neck, 4),
        "quality": film.get("quality"), "reason": film.get("reason"),
        "relaxed_vs_measured": None if measured is None else round(relaxed_neck / measured - 1.0, 6),
    }}
    return Artifact(report=report)


_RIVET_FIELDS = ("centres", "axes", "face", "inner_strip", "outer_strip", "inner_position", "outer_position",
                 "kind", "grip")


_SEGMENT_FIELDS = ("strip", "index", "count", "start", "stop", "tab", "closure")


def _fab_params(p: Any, **extra: Any) -> Any:
    from occa_build.fabrication import fabricate as fab

    return fab.FabParams(
        inner=p.strips.inner, gap=p.strips.gap, allow_discontinuous=p.strips.allow_discontinuous,
        thickness=p.material.thickness, inner_prefix=p.tags.inner_prefix, outer_prefix=p.tags.outer_prefix,
        tab_quads=p.strips.tab_quads, splice_cost=p.strips.splice_cost, **extra,
    )


def splices(p: Any, subdivided: Artifact, relaxed: Artifact) -> Artifact:
    """How every strip is cut: closure tabs on rings, splices where a strip does not fit the cutter's bay."""
    from occa_build.fabrication import fabricate as fab

    params = _fab_params(p, bay=tuple(p.cutter.bay))
    segments = fab.plan_splices(relaxed.arrays["vertices"], subdivided.arrays["faces"], params)
    rows = [[int(getattr(g, k)) for k in _SEGMENT_FIELDS] for g in segments]
    return Artifact(data={"segments": rows})


def fabrication(p: Any, subdivided: Artifact, relaxed: Artifact, splices: Artifact) -> Artifact:
    """Strips, double layer, rivets, tags and unrolled parts (holes, closure tabs, splices)."""
    import numpy as np

    from occa_build.fabrication import fabricate as fab
    from occa_build.fabrication import glb, previews
    from occa_build.fabrication.closures import Segment
    from occa_build.fabrication.parts import pack_parts

    params = _fab_params(
        p, rivet_diameter=p.rivets.diameter, edge_clearance=p.rivets.edge_clearance, text_height=p.tags.text_height,
        engrave=p.tags.engrave, lap_rivets=p.rivets.lap_rivets, label_height=p.tags.label_height,
        engrave_margin=p.tags.margin,
    )
    segments = [Segment(*row[:6], bool(row[6])) for row in splices.data["segments"]]
    faces = subdivided.arrays["faces"]
    result = fab.fabricate(relaxed.arrays["vertices"], faces, params, segments)
    arrays, data = pack_parts(result.parts)
    arrays.update({f"rivets.{k}": getattr(result.rivets, k) for k in _RIVET_FIELDS})
    strip_faces = [st.faces for st in result.strips.strips]
    arrays["strip_faces"] = np.concatenate(strip_faces).astype(np.int64) if strip_faces else np.zeros(0, np.int64)
    arrays["strip_offsets"] = np.concatenate([[0], np.cumsum([len(f) for f in strip_faces])]).astype(np.int64)
    data["strip_family"] = [int(st.family) for st in result.strips.strips]
    data.update({
        "tags": list(result.tags),
        "strip_summaries": list(result.strip_summaries),
        "hole_labels": [list(h) for h in result.hole_labels],
        "singular_vertices": [s if isinstance(s, dict) else str(s) for s in result.strips.singular],
    })
    files = {f"parts/{part.id}.svg": previews.part_svg(part) for part in result.parts}
    files["model/layers.glb"] = glb.layers_glb(result.parts, result.unfolds, result.rivets, params.thickness,
                                               params.gap, params.rivet_diameter)
    counts = dict(result.counts)
    report = {
        "strips": {k.split(".", 1)[1]: v for k, v in counts.items() if k.startswith("strips.")},
        **{k: counts[k] for k in ("rivets", "parts", "splices", "closure_tabs", "singular_vertices", "holes")},
        "fabrication": {"counts": {k: v for k, v in counts.items() if not k.startswith("strips.")},
                        "distortion": result.report, "per_part": list(result.distortion),
                        "singular_vertices": data["singular_vertices"]},
    }
    return Artifact(data=data, arrays=arrays, files=files, report=report)


def _parts(fabrication: Artifact) -> list[Any]:
    from occa_build.fabrication.parts import unpack_parts

    return unpack_parts(fabrication.arrays, fabrication.data)


def _material(p: Any) -> Any:
    from occa_build.fabrication.materials import find_material

    m = p.material
    return find_material(m.name, density=m.density, thickness=m.thickness)


def _material_cutter(p: Any) -> tuple[Any, Any]:
    from occa_build.fabrication.materials import Cutter, check_safety

    c = p.cutter
    material = _material(p)
    cutter = Cutter(kind=c.kind, kerf=c.kerf, tool_diameter=c.tool_diameter, min_hole=c.min_hole,
                    cut_speed=c.cut_speed, engrave_speed=c.engrave_speed,
                    fume_extraction_rated=c.fume_extraction_rated)
    check_safety(material, cutter)
    return material, cutter


def _sheet_spec(p: Any, cutter: Any) -> Any:
    from occa_build.fabrication.nesting import SheetSpec

    sh = p.sheet
    return SheetSpec(width=sh.width, height=sh.height, margin=sh.margin, spacing=sh.spacing, kerf=cutter.gap,
                     rotation=sh.rotation, rotation_step=sh.rotation_step, time_budget=sh.time_budget,
                     compaction=sh.compaction)


def _nest_data(res: Any) -> dict:
    from dataclasses import asdict

    return {"sheets": [asdict(s) for s in res.sheets], "unplaced": [asdict(u) for u in res.unplaced],
            "evaluations": res.evaluations}


COLOURS = ("inner", "outer")


NEST_READS = ("sheet", "cutter.kind", "cutter.kerf", "cutter.tool_diameter", "cutter.min_hole")


def _nest_of(p: Any, fabrication: Artifact, colour: str) -> Artifact:
    """One colour's sheets. The material is not read: the project loader has checked that the cutter
    may cut it, and a sweep over materials then shares the nesting."""
    from occa_build.engine import progress
    from occa_build.fabrication import nesting
    from occa_build.fabrication.materials import Cutter, prepare_parts

    c = p.cutter
    cutter = Cutter(kind=c.kind, kerf=c.kerf, tool_diameter=c.tool_diameter, min_hole=c.min_hole)
    parts = prepare_parts(_parts(fabrication), cutter)
    unknown = sorted({q.colour for q in parts} - set(COLOURS))
    if unknown:
        raise AssertionError(f"parts of colour {unknown[0]!r}: nesting knows only {COLOURS}")
    res = nesting.nest_colour(parts, _sheet_spec(p, cutter), colour, progress.current(), label="")
    return Artifact(data=_nest_data(res))


def nest_inner(p: Any, fabrication: Artifact) -> Artifact:
    """True-shape nesting of the inner parts on their own sheets (its share of the budget)."""
    return _nest_of(p, fabrication, "inner")


def nest_outer(p: Any, fabrication: Artifact) -> Artifact:
    """True-shape nesting of the outer parts on their own sheets (its share of the budget)."""
    return _nest_of(p, fabrication, "outer")


def nesting(p: Any, nest_inner: Artifact, nest_outer: Artifact) -> Artifact:
    """All sheets, inner colour first: the colours nested side by side, joined and reported."""
    from dataclasses import asdict

    from occa_build.fabrication import machine
    from occa_build.fabrication.nesting import merge

    material = _material(p)
    res = merge(_nest_result(c) for c in (nest_inner, nest_outer))
    use = machine.material_use(res, material, p.material.thickness)
    report = {
        "sheets": len(res.sheets),
        "utilization": round(res.utilisation, 6),
        "nesting": {
            "per_sheet": [{"sheet": s.index + 1, "colour": s.colour, "parts": len(s.placements),
                           "utilization": round(s.utilisation, 6)} for s in res.sheets],
            "unplaced": [asdict(u) for u in res.unplaced],
            "material": {"name": material.name, "thickness_mm": p.material.thickness,
                         "density_kg_m3": material.density, "per_colour": [asdict(u) for u in use]},
            "mass_kg": round(sum(u.sheet_mass_kg for u in use), 4),
            "parts_mass_kg": round(sum(u.part_mass_kg for u in use), 4),
        },
    }
    return Artifact(data=_nest_data(res), report=report)


def _nest_result(nesting: Artifact) -> Any:
    from occa_build.fabrication.nesting import NestResult, Placement, SheetLayout, Unplaced

    sheets = tuple(SheetLayout(**{**s, "placements": tuple(Placement(**q) for q in s["placements"])})
                   for s in nesting.data["sheets"])
    return NestResult(sheets, tuple(Unplaced(**u) for u in nesting.data["unplaced"]), nesting.data["evaluations"])


def cutfiles(p: Any, fabrication: Artifact, nesting: Artifact) -> Artifact:
    """One DXF (R2010, mm), SVG and PNG per sheet, and machine time per sheet."""
    from dataclasses import asdict

    from occa_build.fabrication import cutfiles as cf
    from occa_build.fabrication import machine
    from occa_build.fabrication.materials import prepare_parts

    _, cutter = _material_cutter(p)
    parts = prepare_parts(_parts(fabrication), cutter)
    res = _nest_result(nesting)
    files: dict[str, bytes] = {}
    times = []
    formats = p.outputs.cut_formats
    for d in cf.drawings(parts, res, cutter):
        stem = f"cut/{cf.sheet_name(d)}"
        if "dxf" in formats:
            files[f"{stem}.dxf"] = cf.dxf_bytes(d)
        if "svg" in formats:
            files[f"{stem}.svg"] = cf.svg_text(d).encode("utf-8")
        if "png" in formats:
            files[f"{stem}.png"] = cf.png_bytes(d)
        times.append(machine.sheet_time(d, cutter))
    lengths: dict[str, float] = {}
    for t in times:
        for layer, mm in t.lengths.items():
            lengths[layer] = lengths.get(layer, 0.0) + mm
    report = {"cutting": {
        "cutter": cutter.kind,
        "per_sheet": [asdict(t) for t in times],
        "length_mm": {k: round(v, 1) for k, v in sorted(lengths.items())},
        "machine_minutes": round(sum(t.seconds for t in times) / 60.0, 2),
    }}
    return Artifact(files=files, report=report)


def _kit(p: Any, subdivided: Artifact, relaxed: Artifact, fabrication: Artifact) -> Any:
    """Strips (mass from their parts' area) and crossing rivets, as the assembly stage wants them."""
    import numpy as np

    from occa_build.assembly import Kit, ribbon_quads
    from occa_build.fabrication.materials import find_material

    a, d = fabrication.arrays, fabrication.data
    x, faces = relaxed.arrays["vertices"], subdivided.arrays["faces"]
    density = find_material(p.material.name, density=p.material.density).density
    parts = _parts(fabrication)
    area = np.zeros(len(d["tags"]))
    np.add.at(area, [q.strip for q in parts], [abs(q.area()) for q in parts])
    off = a["strip_offsets"]
    ribbons = tuple(ribbon_quads(x, faces, a["strip_faces"][off[i]:off[i + 1]], fam, width=0.72)
                    for i, fam in enumerate(d["strip_family"]))
    crossing = a["rivets.kind"] == 0
    return Kit(tags=tuple(d["tags"]), colours=tuple(s["colour"] for s in d["strip_summaries"]),
               mass=area * 1e-6 * p.material.thickness * 1e-3 * density,
               length=np.array([s["length_mm"] for s in d["strip_summaries"]]), ribbons=ribbons,
               rivet_centres=a["rivets.centres"][crossing], rivet_inner=a["rivets.inner_strip"][crossing],
               rivet_outer=a["rivets.outer_strip"][crossing],
               inner_hole=a["rivets.inner_position"][crossing] + 1,
               outer_hole=a["rivets.outer_position"][crossing] + 1)


def assembly(p: Any, subdivided: Artifact, relaxed: Artifact, fabrication: Artifact) -> Artifact:
    """Pre-assembly groups, the assembly order inside and between them, and the hanging points."""
    from occa_build.assembly import partition, plan, suspend
    from occa_build.assembly import records

    kit = _kit(p, subdivided, relaxed, fabrication)
    a = p.assembly
    grouping = partition(kit, a.groups, tuple(a.box))
    order = plan(kit, grouping)
    hanging = suspend(kit, a.hanging_points)
    summary = records.summary(kit, grouping, order, hanging)
    strips_of_part = fabrication.data["strips"]
    parts_per_group = [sum(1 for s in strips_of_part if int(grouping.strip_group[s]) == g.index)
                       for g in grouping.groups]
    report = {
        "groups": [{**row, "parts": n} for row, n in zip(summary["groups"], parts_per_group)],
        "steps": [{"group": st.group + 1, "step": st.number, "strips": [kit.tags[i] for i in st.strips],
                   "rivets": len(st.rivets), "group_done": st.group_done, "group_total": st.group_total}
                  for st in order.steps],
        "assembly": {k: v for k, v in summary.items() if k not in ("groups", "steps")},
    }
    data = {"grouping": records.grouping_data(grouping), "plan": records.plan_data(order),
            "suspension": records.suspension_data(hanging),
            "part_group": {pid: int(grouping.strip_group[s]) + 1
                           for pid, s in zip(fabrication.data["ids"], strips_of_part)}}
    return Artifact(data=data, report=report)


def _blob(payload: bytes) -> Any:
    """Bytes that pass between tasks without landing in the build folder."""
    import numpy as np

    return np.frombuffer(payload, np.uint8)


def guide_main(p: Any, subdivided: Artifact, relaxed: Artifact, fabrication: Artifact, assembly: Artifact) -> Artifact:
    """The guide's main part, cover to suspension, which needs no sheets: its PDF and its HTML."""
    from occa_build import __version__
    from occa_build.assembly import GuideInfo, records
    from occa_build.assembly.guide import main_documents

    if not p.outputs.guide_formats:
        return Artifact()
    m, pr = p.material, p.project
    info = GuideInfo(name=pr.name, title=pr.title, author=pr.author, paper=p.assembly.paper,
                     spares=p.rivets.spares, rivet_diameter=p.rivets.diameter, thickness=m.thickness,
                     material=m.name, inner_colour=m.inner_colour, outer_colour=m.outer_colour,
                     version=f"occa-build {__version__}",
                     prep_rivets=int((fabrication.arrays["rivets.kind"] != 0).sum()))
    main, opening = main_documents(_kit(p, subdivided, relaxed, fabrication),
                                   records.grouping_from(assembly.data["grouping"]),
                                   records.plan_from(assembly.data["plan"]),
                                   records.suspension_from(assembly.data["suspension"]), info)
    return _guide_part(p, opening, {"main": main})


def _guide_part(p: Any, html: bytes, documents: dict[str, bytes]) -> Artifact:
    """Parts of the guide: the HTML they add to the guide's HTML file, and each one's PDF and page
    labels when wanted, by part name (``guide.PREFIX``)."""
    from occa_build.assembly.guide import guide_pdf

    arrays, labels = {"html": _blob(html)}, {}
    if "pdf" in p.outputs.guide_formats:
        for name, doc in documents.items():
            pdf, pages = guide_pdf(doc, 0)
            arrays[f"pdf.{name}"] = _blob(pdf)
            labels[name] = list(pages)
    return Artifact(data={"labels": labels}, arrays=arrays)


def guide_appendix(p: Any, fabrication: Artifact, nesting: Artifact, assembly: Artifact) -> Artifact:
    """The guide's appendices, which need the sheets: A the bill of materials, B the sheet thumbnails."""
    from occa_build.assembly import BomRow, GuideInfo, records
    from occa_build.assembly.guide import appendix_documents
    from occa_build.fabrication import machine
    from occa_build.fabrication.nesting import placed_parts
    from occa_build.fabrication.previews import sheet_thumbnail_svg

    if not p.outputs.guide_formats:
        return Artifact()
    pr = p.project
    info = GuideInfo(name=pr.name, title=pr.title, author=pr.author, paper=p.assembly.paper)
    res = _nest_result(nesting)
    placed = {q.part_id: q.sheet + 1 for q in res.placements}
    parts = _parts(fabrication)
    bom = [BomRow(q.id, q.strip, q.colour, machine.centreline_length(q), len(q.holes), str(placed.get(q.id, "")))
           for q in parts]
    on_sheet = placed_parts(parts, res)
    sheets = [sheet_thumbnail_svg(s.width, s.height, s.colour, on_sheet[s.index]) for s in res.sheets]
    grouping = records.grouping_from(assembly.data["grouping"])
    bom_doc, sheets_doc, closing = appendix_documents(grouping, info, bom, sheets)
    return _guide_part(p, closing, {"bom": bom_doc, "sheets": sheets_doc})


def guide(p: Any, guide_main: Artifact, guide_appendix: Artifact) -> Artifact:
    """guide/guide.html and guide/guide.pdf: the crew's printed manual, its parts joined."""
    from occa_build.assembly.guide import PREFIX, assemble

    if not p.outputs.guide_formats:
        return Artifact()
    html = guide_main.arrays["html"].tobytes() + guide_appendix.arrays["html"].tobytes()
    files = {}
    if "html" in p.outputs.guide_formats:
        files["guide/guide.html"] = html
    report = {"guide": {"paper": p.assembly.paper}}
    if "pdf" in p.outputs.guide_formats:
        owner = {name: art for art in (guide_main, guide_appendix) for name in art.data["labels"]}
        book = assemble(html, [(owner[name].arrays[f"pdf.{name}"].tobytes(), tuple(owner[name].data["labels"][name]),
                                prefix) for name, prefix in PREFIX.items()])
        files["guide/guide.pdf"] = book.pdf
        report["guide"]["pages"] = len(book.pages)
    return Artifact(files=files, report=report)


def bom(p: Any, fabrication: Artifact, nesting: Artifact, assembly: Artifact) -> Artifact:
    """bom.csv: one row per part with its colour, group, length, holes, sheet and position."""
    from occa_build.fabrication import machine

    rows = machine.bom_rows(_parts(fabrication), _nest_result(nesting), assembly.data["part_group"])
    return Artifact(files={"bom.csv": machine.bom_csv(rows).encode("utf-8")})


# cost: rough seconds of work on the Occa project, only to start the longest chains first
TASKS: tuple[Task, ...] = (
    Task("capture", capture, version=2,
         reads=("topology.rings_from", "capture", "limits.max_image_pixels"),
         files=("topology.rings_from", "capture.calibration"), libs=("numpy", "opencv-contrib-python-headless"),
         doc="boundary rings measured from photos (topology.rings_from)"),
    Task("base_mesh", base_mesh, version=2, reads=("topology", "limits.max_faces"), deps=("capture",),
         libs=("numpy",), files=("topology.path",), doc="base quad mesh of the topology", cost=0.3),
    Task("subdivided", subdivided, version=1, reads=("subdivision.steps", "limits.max_faces"),
         deps=("base_mesh",), libs=("numpy",), doc="Catmull-Clark / refine-strips subdivision"),
    Task("relaxed", relaxed, version=4, reads=("relax",), deps=("subdivided",), libs=("numpy", "scipy"),
         doc="minimal-surface relaxation with the boundary fixed", cost=0.3),
    Task("model", model, version=1, reads=("outputs.model", "relax.tolerance"), deps=("subdivided", "relaxed"),
         libs=("numpy", "trimesh"), doc="surface model files (OBJ with quads, GLB, convergence plot)", cost=0.3),
    Task("film_check", film_check, version=1, deps=("capture", "relaxed"), libs=("numpy",),
         doc="film neck from the photos beside the relaxed neck"),
    Task("splices", splices, version=2,
         reads=("strips", "material.thickness", "tags.inner_prefix", "tags.outer_prefix", "cutter.bay"),
         deps=("subdivided", "relaxed"), libs=("numpy", "shapely"),
         doc="where strips are cut: closure tabs, splices where a strip does not fit the cutter's bay", cost=0.8),
    Task("fabrication", fabrication, version=4,
         reads=("strips", "material.thickness", "rivets.diameter", "rivets.edge_clearance", "rivets.lap_rivets",
                "tags"),
         deps=("subdivided", "relaxed", "splices"), libs=("numpy", "shapely", "trimesh"),
         doc="strips, layers, rivets, tags, unrolled parts with closure tabs and splices", cost=1.5),
    *(Task(f"nest_{c}", fn, version=14, reads=NEST_READS, deps=("fabrication",),
           libs=("numpy", "scipy", "shapely", "opencv-contrib-python-headless", "spyrrow"),
           doc=f"true-shape nesting of the {c} parts", cost=cost)
      for c, fn, cost in zip(COLOURS, (nest_inner, nest_outer), (6.0, 5.5))),
    Task("nesting", nesting, version=6, reads=("material",), deps=tuple(f"nest_{c}" for c in COLOURS),
         libs=("numpy",), doc="all sheets and their material: the colours joined"),
    Task("cutfiles", cutfiles, version=2, reads=("cutter", "material", "outputs.cut_formats"),
         deps=("fabrication", "nesting"), libs=("numpy", "ezdxf", "opencv-contrib-python-headless", "shapely"),
         doc="DXF, SVG and PNG per sheet; machine time", cost=4.5),
    Task("assembly", assembly, version=1,
         reads=("assembly.groups", "assembly.box", "assembly.hanging_points", "material.name",
                "material.density", "material.thickness"),
         deps=("subdivided", "relaxed", "fabrication"), libs=("numpy", "scipy", "networkx"),
         doc="pre-assembly groups, assembly order, hanging points", cost=1.5),
    Task("guide_main", guide_main, version=3,
         reads=("project", "assembly.paper", "rivets.spares", "rivets.diameter", "material", "outputs.guide_formats"),
         deps=("subdivided", "relaxed", "fabrication", "assembly"),
         libs=("numpy", "jinja2", "weasyprint", "pydyf", "fonttools", "shapely"),
         doc="the assembly guide's main part, cover to suspension (HTML + PDF)", cost=9),
    Task("guide_appendix", guide_appendix, version=2, reads=("project", "assembly.paper", "outputs.guide_formats"),
         deps=("fabrication", "nesting", "assembly"),
         libs=("numpy", "jinja2", "weasyprint", "pydyf", "fonttools", "shapely"),
         doc="the assembly guide's appendices: bill of materials and cut sheets (HTML + PDF)", cost=3),
    Task("guide", guide, version=8, reads=("assembly.paper", "outputs.guide_formats"),
         deps=("guide_main", "guide_appendix"), libs=("numpy", "pypdf"),
         doc="printable assembly guide (HTML + PDF): its parts joined, pages numbered 1.., A-1.., B-1..", cost=0.6),
    Task("bom", bom, version=2, deps=("fabrication", "nesting", "assembly"), libs=("shapely",),
         doc="bill of materials (bom.csv)"),
)


# what the tasks import, heaviest first (trimesh 0.6 s, scipy.spatial 0.4 s, weasyprint 0.4 s, ...)
PRELOAD = ("trimesh", "scipy.spatial", "weasyprint", "ezdxf", "scipy.sparse", "networkx", "pypdf", "occa_build.opencv",
           "shapely", "jinja2", "occa_build.assembly.guide", "occa_build.fabrication.nesting",
           "occa_build.fabrication.cutfiles")


def graph() -> Graph:
    return Graph.of(TASKS, PRELOAD)
