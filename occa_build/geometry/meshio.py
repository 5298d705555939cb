"""Quad mesh file formats: OBJ (quads kept, exact shortest-repr coordinates) and GLB."""

from __future__ import annotations

import io

import numpy as np

from occa_build.geometry.quadmesh import QuadMesh


def obj_bytes(mesh: QuadMesh, header: str = "occa-build") -> bytes:
    """Wavefront OBJ with one ``f a b c d`` line per quad; round-trips floats exactly."""
    lines = [f"# {header}", f"# {mesh.n_vertices} vertices, {mesh.n_faces} quads"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in mesh.faces.tolist()]
    return ("\n".join(lines) + "\n").encode("ascii")


def triangulate(faces: np.ndarray) -> np.ndarray:
    """Split each quad along its 0-2 diagonal: (F, 4) -> (2F, 3), orientation kept."""
    return np.concatenate([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]], axis=1).reshape(-1, 3)


def glb_bytes(mesh: QuadMesh, vertex_colors: np.ndarray | None = None) -> bytes:
    """Binary glTF of the triangulated mesh (optionally RGBA uint8 per vertex), deterministic."""
    import trimesh

    tm = trimesh.Trimesh(
        vertices=mesh.vertices,
        faces=triangulate(mesh.faces),
        vertex_colors=vertex_colors,
        process=False,
    )
    buf = io.BytesIO()
    tm.export(buf, file_type="glb")
    return buf.getvalue()
