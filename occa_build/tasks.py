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


def _topology(t: Any, files: dict[str, bytes]) -> Any:
    from occa_build.geometry import pipes, topologies

    if t.kind == "catenoid":
        return topologies.catenoid(t.radius, t.separation, t.around, t.along)
    if t.kind == "four-leg-node":
        return topologies.four_leg_node(t.size, t.outer_scale, t.inner_scale, t.boundary)
    if t.kind == "six-leg-node":
        return topologies.six_leg_node(t.size, t.outer_scale, t.inner_scale, t.boundary)
    if t.kind == "pipe-network":
        import numpy as np

        return pipes.pipe_network(np.asarray(t.nodes, float), [tuple(b) for b in t.branches],
                                  t.radius, t.sides, t.segments)
    if t.kind == "occa":
        return topologies.occa(t.side, t.radius, t.leg, t.sides, t.segments)
    if t.kind == "mesh":
        data = files[t.path]
        if len(data) > t.max_bytes:
            raise UserError(f"topology.path: {t.path} is {len(data):,} bytes, over topology.max_bytes")
        return topologies.from_obj(data)
    raise UserError(f"topology.kind: {t.kind!r} is not implemented")  # pragma: no cover


def base_mesh(p: Any, files: dict[str, bytes]) -> Artifact:
    """The topology's base quad mesh, boundary vertices fixed, boundary curves exact."""
    from occa_build.geometry import quadmesh

    try:
        base = _topology(p.topology, files)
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

    base = base_of(subdivided)
    r = p.relax
    try:
        if r.method == "minimal":
            x, info = relax.relax_minimal(base.mesh, tol=r.tolerance, max_iterations=r.max_iterations,
                                          tangential_weight=r.tangential)
        elif r.method == "springs":
            x, info = relax.relax_springs(base.mesh)
        else:
            return Artifact(arrays={"vertices": base.mesh.vertices,
                                    "displacement": np.zeros(base.mesh.n_vertices)},
                            data={"residuals": []}, report={"relax": {"method": "none"}})
    except relax.SurfaceCollapseError as exc:
        raise UserError(f"relax: {exc}") from None
    except ValueError as exc:
        raise UserError(f"relax: {exc}") from None
    summary = info.summary()
    if r.method == "minimal" and not info.converged:
        summary["warning"] = (f"not converged after {info.iterations} iterations: max |H|·L "
                              f"{info.max_curvature:.3g} > relax.tolerance {r.tolerance:g}")
    return Artifact(arrays={"vertices": x, "displacement": info.displacement},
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


_RIVET_FIELDS = ("centres", "axes", "face", "inner_strip", "outer_strip", "inner_position", "outer_position",
                 "kind", "grip")


def fabrication(p: Any, subdivided: Artifact, relaxed: Artifact) -> Artifact:
    """Strips, double layer, rivets, tags and unrolled parts (holes, closure tabs, splices)."""
    from occa_build.fabrication import fabricate as fab
    from occa_build.fabrication import glb, previews
    from occa_build.fabrication.parts import pack_parts

    params = fab.FabParams(
        inner=p.strips.inner, gap=p.strips.gap, allow_discontinuous=p.strips.allow_discontinuous,
        thickness=p.material.thickness, rivet_diameter=p.rivets.diameter,
        edge_clearance=p.rivets.edge_clearance, inner_prefix=p.tags.inner_prefix,
        outer_prefix=p.tags.outer_prefix, text_height=p.tags.text_height, engrave=p.tags.engrave,
        sheet_width=p.sheet.width, sheet_height=p.sheet.height, sheet_margin=p.sheet.margin,
        tab_quads=p.strips.tab_quads, lap_rivets=p.rivets.lap_rivets, label_height=p.tags.label_height,
        engrave_margin=p.tags.margin,
    )
    faces = subdivided.arrays["faces"]
    result = fab.fabricate(relaxed.arrays["vertices"], faces, params)
    arrays, data = pack_parts(result.parts)
    arrays.update({f"rivets.{k}": getattr(result.rivets, k) for k in _RIVET_FIELDS})
    data.update({
        "tags": list(result.tags),
        "strips": list(result.strip_summaries),
        "hole_labels": [list(h) for h in result.hole_labels],
        "singular_vertices": [s if isinstance(s, dict) else str(s) for s in result.strips.singular],
    })
    files = {f"parts/{part.id}.svg": previews.part_svg(part) for part in result.parts}
    files["model/layers.glb"] = glb.layers_glb(result.parts, result.unfolds, result.rivets, params.thickness,
                                               params.gap, params.rivet_diameter)
    counts = dict(result.counts)
    report = {"strips": {k.split(".", 1)[1]: v for k, v in counts.items() if k.startswith("strips.")},
              "fabrication": {**{k: v for k, v in counts.items() if not k.startswith("strips.")},
                              "distortion": result.report,
                              "parts_list": list(result.distortion)}}
    return Artifact(data=data, arrays=arrays, files=files, report=report)


TASKS: tuple[Task, ...] = (
    Task("base_mesh", base_mesh, version=1, reads=("topology", "limits.max_faces"), libs=("numpy",),
         files=("topology.path",), doc="base quad mesh of the topology"),
    Task("subdivided", subdivided, version=1, reads=("subdivision.steps", "limits.max_faces"),
         deps=("base_mesh",), libs=("numpy",), doc="Catmull-Clark / refine-strips subdivision"),
    Task("relaxed", relaxed, version=1, reads=("relax",), deps=("subdivided",), libs=("numpy", "scipy"),
         doc="minimal-surface relaxation with the boundary fixed"),
    Task("model", model, version=1, reads=("outputs.model", "relax.tolerance"), deps=("subdivided", "relaxed"),
         libs=("numpy", "trimesh"), doc="surface model files (OBJ with quads, GLB, convergence plot)"),
    Task("fabrication", fabrication, version=1,
         reads=("strips", "material.thickness", "rivets.diameter", "rivets.edge_clearance", "rivets.lap_rivets",
                "tags", "sheet.width", "sheet.height", "sheet.margin"),
         deps=("subdivided", "relaxed"), libs=("numpy", "shapely", "trimesh"),
         doc="strips, layers, rivets, tags, unrolled parts with closure tabs and splices"),
)


def graph() -> Graph:
    return Graph.of(TASKS)
