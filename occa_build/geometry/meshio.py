"""Quad mesh file formats: OBJ read/write (quads kept, exact shortest-repr coordinates) and GLB."""

from __future__ import annotations

import io

import numpy as np

from occa_build.geometry.quadmesh import QuadMesh, edges, half_edges


def obj_bytes(mesh: QuadMesh, header: str = "occa-build") -> bytes:
    """Wavefront OBJ with one ``f a b c d`` line per quad; round-trips floats exactly."""
    lines = [f"# {header}", f"# {mesh.n_vertices} vertices, {mesh.n_faces} quads"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in mesh.faces.tolist()]
    return ("\n".join(lines) + "\n").encode("ascii")


def read_obj(data: bytes) -> QuadMesh:
    """Parse a Wavefront OBJ of quads; ValueError naming the line for anything else.

    Accepts ``v x y z [w]`` and ``f a b c d`` (``a/t/n`` and negative indices allowed); other
    records (vt, vn, g, o, s, usemtl, ...) are ignored. Rejects non-quad faces, bad indices,
    repeated corners, edges shared by more than two faces and inconsistently oriented faces.
    """
    lines = data.decode("utf-8", errors="replace").splitlines()
    lines = [ln.split("#", 1)[0].strip() if "#" in ln else ln.strip() for ln in lines]
    fast = _parse_fast(lines)
    if fast is not None:
        verts, faces, face_line = fast
    else:
        verts, faces, face_line = _parse_rows(lines)
    if not len(faces):
        raise ValueError("OBJ has no faces")
    srt = np.sort(faces, axis=1)
    rep = (srt[:, 1:] == srt[:, :-1]).any(axis=1)
    if rep.any():
        n_face = int(np.flatnonzero(rep)[0])
        raise ValueError(f"line {face_line[n_face]}: face {n_face} repeats a vertex")
    _check_obj_manifold(faces, face_line)
    return QuadMesh(verts, faces)


def _parse_fast(lines: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Bulk parse with numpy; None whenever anything is unusual (then the checked path runs)."""
    v_at = [k for k, ln in enumerate(lines) if ln[:2] == "v "]
    f_at = [k for k, ln in enumerate(lines) if ln[:2] == "f "]
    if not f_at or any("/" in lines[k] for k in f_at):
        return None
    try:
        verts = np.loadtxt([lines[k][2:] for k in v_at], dtype=np.float64, ndmin=2)
        faces = np.loadtxt([lines[k][2:] for k in f_at], dtype=np.int64, ndmin=2)
    except ValueError:
        return None
    if verts.shape[1] != 3 or faces.shape[1] != 4 or faces.min() < 1 or faces.max() > len(verts):
        return None
    if v_at and f_at and v_at[-1] > f_at[0]:
        return None
    return verts, faces - 1, np.asarray(f_at, np.int64) + 1


def _parse_rows(lines: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line-by-line parse that names the offending line on any error."""
    rows = [ln.split() for ln in lines]
    v_at = [k for k, r in enumerate(rows) if r and r[0] == "v"]
    f_at = [k for k, r in enumerate(rows) if r and r[0] == "f"]
    for k in v_at:
        if len(rows[k]) not in (4, 5):
            raise ValueError(f"line {k + 1}: vertex needs 3 coordinates: {lines[k].strip()!r}")
    try:
        verts = np.array([rows[k][1:4] for k in v_at], dtype=np.float64).reshape(-1, 3)
    except ValueError:
        bad = next(k for k in v_at if not _floats(rows[k][1:4]))
        raise ValueError(f"line {bad + 1}: bad vertex {lines[bad].strip()!r}") from None
    for n_face, k in enumerate(f_at):
        if len(rows[k]) != 5:
            raise ValueError(
                f"line {k + 1}: face {n_face} has {len(rows[k]) - 1} corners; "
                "only quads are supported (strips need quad faces)"
            )
    tokens = [t for k in f_at for t in rows[k][1:]]
    if any("/" in t for t in tokens):
        tokens = [t.split("/", 1)[0] for t in tokens]
    try:
        idx = np.array(tokens, dtype=np.int64).reshape(-1, 4) if tokens else np.zeros((0, 4), np.int64)
    except ValueError:
        bad = next(k for k in f_at if not _ints(rows[k][1:]))
        raise ValueError(f"line {bad + 1}: bad face {lines[bad].strip()!r}") from None
    v_line = np.asarray(v_at, np.int64)
    f_line = np.asarray(f_at, np.int64)
    defined = np.searchsorted(v_line, f_line)
    idx = np.where(idx > 0, idx - 1, defined[:, None] + idx)
    out = (idx < 0) | (idx >= defined[:, None])
    if out.any():
        n_face = int(np.flatnonzero(out.any(axis=1))[0])
        raise ValueError(f"line {f_line[n_face] + 1}: face {n_face} refers to a vertex not defined before it")
    return verts, idx, f_line + 1


def _floats(tokens: list[str]) -> bool:
    """Whether every token parses as a float."""
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return True


def _ints(tokens: list[str]) -> bool:
    """Whether every token's leading index parses as an int."""
    try:
        [int(t.split("/", 1)[0]) for t in tokens]
    except ValueError:
        return False
    return True


def _check_obj_manifold(faces: np.ndarray, lines: np.ndarray) -> None:
    """Raise ValueError naming edge, faces and OBJ lines of a non-manifold or flipped edge."""
    uniq, inverse = edges(faces)
    counts = np.bincount(inverse, minlength=len(uniq))
    if counts.max() > 2:
        e = int(np.flatnonzero(counts > 2)[0])
        users = np.flatnonzero(inverse == e) // 4
        a, b = (uniq[e] + 1).tolist()
        raise ValueError(
            f"non-manifold edge {e} (vertices {a}-{b}) is shared by {counts[e]} faces "
            f"{users.tolist()} on lines {lines[users].tolist()}; at most two faces may share an edge"
        )
    he = half_edges(faces)
    keys = he[:, 0] * (int(he.max()) + 1) + he[:, 1]
    order = np.argsort(keys, kind="stable")
    same = np.flatnonzero(keys[order][1:] == keys[order][:-1])
    if same.size:
        h0, h1 = int(order[same[0]]), int(order[same[0] + 1])
        a, b = (he[h1] + 1).tolist()
        raise ValueError(
            f"edge {a}-{b} runs the same way in faces {h0 // 4} and {h1 // 4} (lines {lines[h0 // 4]} "
            f"and {lines[h1 // 4]}): faces must be consistently oriented"
        )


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
