"""Base quad meshes for each ``topology.kind``; every generator returns a ``Base``.

A ``Base`` is a QuadMesh (``fixed`` = boundary vertices) plus the exact curves its boundary
loops lie on. Units are whatever the caller uses (the spec uses millimetres).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from occa_build.geometry.curves import Base, BoundaryCurve
from occa_build.geometry.meshio import read_obj
from occa_build.geometry.quadmesh import QuadMesh, boundary_loops


def coaxial_rings(rings: Sequence[tuple[float, float]], around: int, along: int) -> Base:
    """Film through coaxial circles ``rings = [(z, radius), ...]`` (z increasing), all fixed.

    ``around`` quads around the z axis, ``along`` quads between consecutive rings; faces are
    counter-clockwise seen from outside (normals away from the axis).
    """
    rings = [(float(z), float(r)) for z, r in rings]
    if len(rings) < 2:
        raise ValueError("a coaxial film needs at least two rings")
    zs = np.array([z for z, _ in rings])
    rs = np.array([r for _, r in rings])
    if np.any(np.diff(zs) <= 0) or np.any(rs <= 0):
        raise ValueError("rings must have increasing z and positive radii")
    if around < 3 or along < 1:
        raise ValueError("need around >= 3 and along >= 1")
    t = np.linspace(0.0, 1.0, along + 1)[:-1]
    z = np.concatenate([zs[i] + (zs[i + 1] - zs[i]) * t for i in range(len(zs) - 1)] + [zs[-1:]])
    r = np.concatenate([rs[i] + (rs[i + 1] - rs[i]) * t for i in range(len(rs) - 1)] + [rs[-1:]])
    theta = 2.0 * np.pi * np.arange(around) / around
    rows = len(z)
    vertices = np.stack(
        [np.outer(r, np.cos(theta)), np.outer(r, np.sin(theta)), np.repeat(z[:, None], around, axis=1)],
        axis=-1,
    ).reshape(-1, 3)
    i = np.arange(around)
    j = np.arange(rows - 1)[:, None]
    a = j * around + i
    b = j * around + (i + 1) % around
    faces = np.stack([a, b, b + around, a + around], axis=-1).reshape(-1, 4)
    fixed = np.zeros(len(vertices), bool)
    curves = []
    for k, (zk, rk) in enumerate(rings):
        idx = k * along * around + i
        fixed[idx] = True
        curves.append(BoundaryCurve("circle", idx, centre=(0.0, 0.0, zk), normal=(0.0, 0.0, 1.0), radius=rk))
    return Base(QuadMesh(vertices, faces, fixed), tuple(curves))


def catenoid(radius: float, separation: float, around: int, along: int) -> Base:
    """Two coaxial rings (radius, z = -h/2 and +h/2) joined by a cylinder of quads, both fixed."""
    return coaxial_rings([(-separation / 2.0, radius), (separation / 2.0, radius)], around, along)


def from_obj(data: bytes) -> Base:
    """A user's quad OBJ; naked edges are fixed and kept exactly as polylines (corners pinned)."""
    mesh = read_obj(data)
    loops = boundary_loops(mesh.faces)
    fixed = mesh.fixed.copy()
    curves = []
    for loop in loops:
        fixed[loop] = True
        curves.append(BoundaryCurve("polyline", loop, points=mesh.vertices[loop], corners=loop))
    return Base(QuadMesh(mesh.vertices, mesh.faces, fixed), tuple(curves))


def _polyhedron_node(
    corners: np.ndarray, polygons: np.ndarray, outer_scale: float, inner_scale: float, boundary: str
) -> Base:
    """Each polygon of a convex polyhedron scaled about its centre (fixed, open) and joined by
    one ring of quads to the same polygon of a copy shrunk about the origin.

    Inner vertices get valence 2 x (polygons per corner), boundary vertices valence 2; with
    ``boundary="circle"`` the outer polygons are put on their circumcircles, which become the
    exact boundary curves.
    """
    if not 0.0 < inner_scale < 1.0 or not 0.0 < outer_scale < 1.0:
        raise ValueError("outer_scale and inner_scale must be in (0, 1)")
    if boundary not in ("polygon", "circle"):
        raise ValueError("boundary must be 'polygon' or 'circle'")
    nc = len(corners)
    inner = inner_scale * corners
    verts = [inner]
    faces, curves = [], []
    fixed = [np.zeros(nc, bool)]
    start = nc
    for poly in polygons:
        k = len(poly)
        p = corners[poly]
        c = p.mean(axis=0)
        if np.cross(p[1] - p[0], p[2] - p[0]) @ c < 0:
            poly, p = poly[::-1], p[::-1]
        outer = c + outer_scale * (p - c)
        if boundary == "circle":
            rad = np.linalg.norm(outer - c, axis=1).mean()
            d = outer - c
            outer = c + rad * d / np.linalg.norm(d, axis=1, keepdims=True)
        idx = start + np.arange(k)
        verts.append(outer)
        fixed.append(np.ones(k, bool))
        nxt = np.roll(np.arange(k), -1)
        faces.append(np.stack([idx[nxt], idx, poly, poly[nxt]], axis=1))
        normal = c / np.linalg.norm(c)
        if boundary == "circle":
            curves.append(BoundaryCurve("circle", idx, centre=c, normal=normal, radius=rad))
        else:
            curves.append(BoundaryCurve("polyline", idx, points=outer, corners=idx))
        start += k
    mesh = QuadMesh(np.concatenate(verts), np.concatenate(faces), np.concatenate(fixed))
    return Base(mesh, tuple(curves))


def four_leg_node(size: float = 1000.0, outer_scale: float = 0.6, inner_scale: float = 0.25,
                  boundary: str = "polygon") -> Base:
    """The paper's Figure 2 node: a tetrahedron's faces, scaled down and open, each joined by
    three quads to a small central tetrahedron (12 quads; inner valence 6, boundary 2).

    ``size`` is the circumradius of the tetrahedron.
    """
    corners = size / np.sqrt(3.0) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    polygons = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
    return _polyhedron_node(corners, polygons, outer_scale, inner_scale, boundary)


def six_leg_node(size: float = 1000.0, outer_scale: float = 0.6, inner_scale: float = 0.3,
                 boundary: str = "circle") -> Base:
    """Schwarz P unit: a cube's six faces, scaled down and open, each joined by four quads to a
    small central cube (24 quads; inner valence 6, boundary 2). ``size`` is the cube edge."""
    h = size / 2.0
    corners = h * np.array(
        [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]],
        float,
    )
    polygons = np.array(
        [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 4, 7, 3]]
    )
    return _polyhedron_node(corners, polygons, outer_scale, inner_scale, boundary)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation matrix taking unit vector ``a`` to unit vector ``b`` (not opposite)."""
    v = np.cross(a, b)
    c = float(a @ b)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def occa_network(
    side: float = 1100.0,
    leg: float = 550.0,
    extra: tuple[tuple[int, str], ...] = ((0, "up"), (2, "down")),
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Line network of the paper's Occa: a closed pentagonal ring of four-legged nodes.

    Each ring node sits where two dodecahedra share a face: two ring branches (the shared
    face's edges) plus one leg up and one down (the third edge of each dodecahedron). The
    legs listed in ``extra`` lead (length ``side``) to further four-legged nodes, whose other
    three legs, and all other vertical legs, are open stubs of length ``leg``.
    Returns node positions (N, 3) in mm and branches (i, j).
    """
    k = np.arange(5)
    rho = side / (2.0 * np.sin(np.pi / 5))
    ring = np.stack([rho * np.cos(2 * np.pi * k / 5), rho * np.sin(2 * np.pi * k / 5), np.zeros(5)], axis=1)
    nodes = [p for p in ring]
    branches = [(int(i), int((i + 1) % 5)) for i in k]
    along_b = np.cos(0.6 * np.pi) / np.cos(0.3 * np.pi)
    up_z = np.sqrt(1.0 - along_b**2)
    for i in k.tolist():
        b = -ring[i] / rho
        d_ring = (ring[(i + 1) % 5] - ring[i]) / side
        d_up = along_b * b + up_z * np.array([0.0, 0.0, 1.0])
        d_down = along_b * b - up_z * np.array([0.0, 0.0, 1.0])
        for name, d in (("up", d_up), ("down", d_down)):
            if (i, name) in extra:
                q = ring[i] + side * d
                nodes.append(q)
                c = len(nodes) - 1
                branches.append((i, c))
                rot = _rotation_between(d_down if name == "up" else d_up, -d)
                prev_ring = (ring[(i - 1) % 5] - ring[i]) / side
                for e in (rot @ d_ring, rot @ prev_ring, rot @ d):
                    nodes.append(q + leg * e)
                    branches.append((c, len(nodes) - 1))
            else:
                nodes.append(ring[i] + leg * d)
                branches.append((i, len(nodes) - 1))
    return np.asarray(nodes), branches


def occa(
    side: float = 1100.0,
    radius: float = 450.0,
    leg: float = 550.0,
    sides: int = 8,
    segments: int = 4,
) -> Base:
    """The paper's Occa installation (section 5.3) as a pipe network of octagonal tubes.

    7 four-legged nodes, 21 branches, 14 open ends; 8 x 4 quads per branch (672), so
    ``refine_strips`` gives 16 x 4 per branch = 1,344 quads: 84 closed inner ring strips,
    112 open outer strips, one rivet per quad. Millimetres: ring side 1.1 m, pipe radius
    450 mm, open stubs 550 mm; about 3.6 m across.
    """
    from occa_build.geometry.pipes import pipe_network

    nodes, branches = occa_network(side, leg)
    return pipe_network(nodes, branches, radius, sides, segments)


# The srs net (Laves graph, one labyrinth of the gyroid), I4_132 Wyckoff 8a, in cell units.
SRS_NODES = np.array([[1, 1, 1], [3, 7, 5], [7, 5, 3], [5, 3, 7],
                      [5, 5, 5], [7, 3, 1], [3, 1, 7], [1, 7, 3]], np.float64) / 8.0


def _srs_edges() -> np.ndarray:
    """The 12 edges of the srs net per cell: rows (i, j, sx, sy, sz) joining node i to node j of cell + s."""
    shifts = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    d = SRS_NODES[None, :, None] + shifts[None, None] - SRS_NODES[:, None, None]
    i, j, k = np.nonzero(np.abs(np.linalg.norm(d, axis=-1) - np.sqrt(2.0) / 4.0) < 1e-9)
    keep = i < j
    return np.column_stack([i[keep], j[keep], shifts[k[keep]]])


SRS_EDGES = _srs_edges()


SRS_WINDOW = np.array([0.0, 0.0, 0.25])


def srs_network(cell: float, cells: tuple[int, int, int] = (1, 1, 1)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line network of one gyroid labyrinth (the srs net) on a box of ``cells`` cubic cells.

    Every cell holds 8 three-valent nodes. The box is the window ``SRS_WINDOW + [0, cells)``
    (in cells), shifted a quarter period along z so that even one cell is a single connected
    piece (the unshifted cell cuts a three-legged corner junction off). Its faces cut edges at
    their midpoints; a cut edge ends there as an open stub, and since the edge runs straight on
    into the next cell, the open rings of neighbouring patches coincide: patches tile. Every
    face of every boundary cell carries two open ends. The box is centred on the origin, cell
    edge ``cell`` (mm). Returns nodes (N, 3), branches (B, 2) and which branches are stubs (B,).
    """
    n = np.asarray(cells, np.int64)
    grid = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1).reshape(-1, 3)
    local = (SRS_NODES - SRS_WINDOW) % 1.0 + SRS_WINDOW
    nodes = (grid[:, None, :] + local[None]).reshape(-1, 3)
    c = np.repeat(grid, len(SRS_EDGES), axis=0)
    e = np.tile(SRS_EDGES, (len(grid), 1))
    d = SRS_NODES[e[:, 1]] + e[:, 2:] - SRS_NODES[e[:, 0]]
    a = np.ravel_multi_index(tuple(c.T), tuple(n)) * 8 + e[:, 0]
    b = np.ravel_multi_index(tuple(c.T), tuple(n)) * 8 + e[:, 1]

    def cell_of(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.floor(points - SRS_WINDOW + 1e-9).astype(np.int64)
        inside = np.all((k >= 0) & (k < n), axis=1)
        return np.where(inside[:, None], k, 0), inside

    fwd_cell, fwd_in = cell_of(nodes[a] + d)
    _, back_in = cell_of(nodes[b] - d)
    full = np.column_stack([a[fwd_in], np.ravel_multi_index(tuple(fwd_cell[fwd_in].T), tuple(n)) * 8 + e[fwd_in, 1]])
    starts = np.concatenate([a[~fwd_in], b[~back_in]])
    ends = np.concatenate([nodes[a[~fwd_in]] + 0.5 * d[~fwd_in], nodes[b[~back_in]] - 0.5 * d[~back_in]])
    branches = np.concatenate([full, np.column_stack([starts, len(nodes) + np.arange(len(starts))])])
    stub = np.arange(len(branches)) >= len(full)
    order = np.lexsort((branches[:, 1], branches[:, 0]))
    centre = SRS_WINDOW + 0.5 * n
    return (np.concatenate([nodes, ends]) - centre) * cell, branches[order], stub[order]


def srs_counts(cells: tuple[int, int, int]) -> tuple[int, int]:
    """(branches between nodes, open stubs) of ``srs_network(cell, cells)``, without building it."""
    n = np.asarray(cells, np.int64)
    local = (SRS_NODES - SRS_WINDOW) % 1.0 + SRS_WINDOW
    d = SRS_NODES[SRS_EDGES[:, 1]] + SRS_EDGES[:, 2:] - SRS_NODES[SRS_EDGES[:, 0]]
    shift = np.floor(local[SRS_EDGES[:, 0]] + d - SRS_WINDOW + 1e-9).astype(np.int64)
    full = int(np.prod(np.maximum(n - np.abs(shift), 0), axis=1).sum())
    return full, 24 * int(np.prod(n)) - 2 * full


def gyroid(cell: float = 1200.0, radius: float = 220.0, cells: tuple[int, int, int] = (1, 1, 1),
           sides: int = 8, segments: int = 4, hoops: bool = True) -> Base:
    """A gyroid patch: quad tubes on one srs labyrinth of ``cells``, open ends fixed on the box faces.

    Each cubic cell of edge ``cell`` holds 8 three-legged nodes and 12 branches of length
    ``cell * sqrt(2) / 4``; branches leaving the box end as half-length stubs (``segments // 2``
    quads along) whose open rings are centred on the box faces, two per face of each boundary
    cell. Tube radius about 0.18 cell fills half the cell, as the gyroid's labyrinths do. Every
    junction is 3-valent, so its two poles have valence 6 and all valences stay even.
    ``hoops`` holds the middle ring of every branch between two nodes: those tubes have no
    boundary of their own and pinch without it (h / r about 1.9).
    """
    from occa_build.geometry.pipes import pipe_network

    nodes, branches, stub = srs_network(cell, cells)
    segs = np.where(stub, max(segments // 2, 1), segments)
    axes = np.zeros_like(nodes)
    junction, end = branches[stub, 0], branches[stub, 1]
    axes[end] = srs_axes()[srs_type(2.0 * nodes[end] - nodes[junction], cell, cells)]
    return pipe_network(nodes, [tuple(b) for b in branches.tolist()], radius, sides, segments,
                        node_axes=axes, hoops=hoops, branch_segments=segs.tolist())


def srs_axes() -> np.ndarray:
    """(8, 3) pole axis of each srs node type: the normal of its three coplanar legs."""
    from occa_build.geometry.pipes import node_axis

    d = SRS_NODES[SRS_EDGES[:, 1]] + SRS_EDGES[:, 2:] - SRS_NODES[SRS_EDGES[:, 0]]
    legs = [np.concatenate([d[SRS_EDGES[:, 0] == t], -d[SRS_EDGES[:, 1] == t]]) for t in range(8)]
    return np.array([node_axis(v / np.linalg.norm(v, axis=1, keepdims=True)) for v in legs])


def srs_type(points: np.ndarray, cell: float, cells: tuple[int, int, int]) -> np.ndarray:
    """Which of the 8 srs node types sits at each of ``points`` (mm, as ``srs_network`` places them)."""
    p = points / cell + SRS_WINDOW + 0.5 * np.asarray(cells)
    off = p[:, None, :] - SRS_NODES[None]
    return np.argmin(np.linalg.norm(off - np.round(off), axis=2), axis=1)


STAR_CRITICAL_LENGTH_RATIO = (1.1, 1.2)


def pipe_star(legs: int = 3, length: float = 500.0, radius: float = 500.0, sides: int = 8,
              segments: int = 4) -> Base:
    """A planar star of ``legs`` equal pipes from one junction, open ends fixed (pipe-network sample).

    ``length`` runs from the junction centre to each open ring. A soap film spans it only while
    ``length / radius`` stays small: for three legs it relaxes up to 1.1 and pinches from 1.2
    (``STAR_CRITICAL_LENGTH_RATIO``, measured; two legs are a catenoid, limit 0.663). The
    default 1.0 is a metre-wide tripod.
    """
    from occa_build.geometry.pipes import pipe_network

    ang = 2.0 * np.pi * np.arange(legs) / legs
    ends = length * np.stack([np.cos(ang), np.sin(ang), np.zeros(legs)], axis=1)
    nodes = np.concatenate([np.zeros((1, 3)), ends])
    return pipe_network(nodes, [(0, i + 1) for i in range(legs)], radius, sides, segments)
