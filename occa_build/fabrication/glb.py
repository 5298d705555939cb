"""A binary glTF of the built layers: black inner parts, white outer parts, rivets as cylinders.

Each part is drawn as its developed triangles on its own layer (tabs one sheet further out),
narrowed by ``gap / 2`` along every rung so same-colour neighbours show their gap. The bytes
depend only on the inputs.
"""

from __future__ import annotations

import io

import numpy as np

from occa_build.fabrication.layers import TRI_CORNERS
from occa_build.fabrication.parts import Part
from occa_build.fabrication.rivets import Rivets
from occa_build.fabrication.unroll import Unfolded

COLOURS = {"inner": (28, 28, 28, 255), "outer": (242, 242, 236, 255), "rivets": (170, 175, 185, 255)}


def _narrowed(unf: Unfolded, gap: float) -> np.ndarray:
    """(2m, 3, 3) layer triangles with each rung shortened by ``gap / 2`` at both ends."""
    q = unf.corners3d.copy()
    x = unf.exits
    r = np.arange(unf.n_cells)
    for lc, rc in (((x + 2) % 4, (x + 3) % 4), ((x + 1) % 4, x % 4)):
        left, right = q[r, lc], q[r, rc]
        d = right - left
        ln = np.linalg.norm(d, axis=1, keepdims=True)
        step = np.minimum(0.5 * gap, 0.45 * ln) * d / np.maximum(ln, 1e-300)
        q[r, lc] = left + step
        q[r, rc] = right - step
    return q[r[:, None, None], TRI_CORNERS[unf.diag]].reshape(-1, 3, 3)


def _both_sides(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of triangles drawn double-sided (a sheet is seen from both faces)."""
    v = tris.reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    return v, np.concatenate([f, f[:, ::-1]])


def _cylinders(rivets: Rivets, radius: float, thickness: float, sections: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Closed prisms along every rivet axis, long enough for its grip."""
    ang = 2.0 * np.pi * np.arange(sections) / sections
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) * radius
    n = len(rivets)
    if not n:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    ax = rivets.axes
    helper = np.where(np.abs(ax[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(ax, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(ax, e1)
    half = 0.5 * (rivets.grip * thickness + 1.0)
    rim = ring[None, :, :1] * e1[:, None] + ring[None, :, 1:] * e2[:, None]
    top = rivets.centres[:, None] + rim + (half[:, None] * ax)[:, None]
    bot = rivets.centres[:, None] + rim - (half[:, None] * ax)[:, None]
    verts = np.concatenate([bot, top], axis=1).reshape(-1, 3)
    k = np.arange(sections)
    k1 = (k + 1) % sections
    side = np.concatenate([np.stack([k, k1, k1 + sections], 1), np.stack([k, k1 + sections, k + sections], 1)])
    fan = np.arange(1, sections - 1)
    caps = np.concatenate([np.stack([np.zeros_like(fan), fan + 1, fan], 1),
                           np.stack([np.zeros_like(fan), fan, fan + 1], 1) + sections])
    one = np.concatenate([side, caps])
    faces = (one[None] + (2 * sections * np.arange(n))[:, None, None]).reshape(-1, 3)
    return verts, faces


def layers_glb(parts: tuple[Part, ...], unfolds: tuple[Unfolded, ...], rivets: Rivets, thickness: float,
               gap: float = 0.0, rivet_diameter: float = 4.1) -> bytes:
    """GLB with nodes ``inner``, ``outer`` (double-sided sheets) and ``rivets``."""
    import trimesh

    scene = trimesh.Scene()
    for colour in ("inner", "outer"):
        tris = [_narrowed(u, gap) for q, u in zip(parts, unfolds) if q.colour == colour]
        if not tris:
            continue
        v, f = _both_sides(np.concatenate(tris))
        mesh = trimesh.Trimesh(v, f, process=False)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(COLOURS[colour], (len(f), 1)))
        scene.add_geometry(mesh, node_name=colour, geom_name=colour)
    v, f = _cylinders(rivets, 0.5 * rivet_diameter, thickness)
    if len(f):
        mesh = trimesh.Trimesh(v, f, process=False)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(COLOURS["rivets"], (len(f), 1)))
        scene.add_geometry(mesh, node_name="rivets", geom_name="rivets")
    buf = io.BytesIO()
    scene.export(buf, file_type="glb")
    return buf.getvalue()
