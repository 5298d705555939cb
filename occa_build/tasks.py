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


def mesh_artifact(mesh: Any, data: dict[str, Any] | None = None, report: dict[str, Any] | None = None) -> Artifact:
    return Artifact(
        data=data or {},
        arrays={"vertices": mesh.vertices, "faces": mesh.faces, "fixed": mesh.fixed},
        report=report or {},
    )


def mesh_of(artifact: Artifact) -> Any:
    from occa_build.geometry.quadmesh import QuadMesh

    a = artifact.arrays
    return QuadMesh(a["vertices"], a["faces"], a["fixed"])


def base_mesh(p: Any) -> Artifact:
    """The topology's base quad mesh, boundary vertices marked fixed."""
    from occa_build.geometry import topologies

    t = p.topology
    if t.kind == "catenoid":
        mesh = topologies.catenoid(t.radius, t.separation, t.around, t.along).mesh
    else:  # pragma: no cover - the spec admits only implemented kinds
        raise UserError(f"topology.kind: {t.kind!r} is not implemented")
    return mesh_artifact(mesh, report={"base": {"vertices": mesh.n_vertices, "quads": mesh.n_faces}})


def model(p: Any, base_mesh: Artifact) -> Artifact:
    """model/surface.obj (quads, exact coordinates) and model/surface.glb."""
    from occa_build.geometry import meshio, quadmesh

    mesh = mesh_of(base_mesh)
    files: dict[str, bytes] = {}
    if p.outputs.model:
        files["model/surface.obj"] = meshio.obj_bytes(mesh)
        files["model/surface.glb"] = meshio.glb_bytes(mesh)
    report = {
        "model": {
            "vertices": mesh.n_vertices,
            "quads": mesh.n_faces,
            "euler_characteristic": quadmesh.euler_characteristic(mesh.faces, mesh.n_vertices),
            "boundary_loops": len(quadmesh.boundary_loops(mesh.faces)),
        }
    }
    return Artifact(files=files, report=report)


TASKS: tuple[Task, ...] = (
    Task("base_mesh", base_mesh, version=1, reads=("topology",), libs=("numpy",),
         doc="base quad mesh of the topology"),
    Task("model", model, version=1, reads=("outputs.model",), deps=("base_mesh",),
         libs=("numpy", "trimesh"), doc="surface model files (OBJ with quads, GLB)"),
)


def graph() -> Graph:
    return Graph.of(TASKS)
