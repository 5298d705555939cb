"""Quad pipe networks (like Rhino's SubDMultiPipe): tubes along branches, glued at nodes.

Each branch is a tube of ``sides`` quads around and ``segments`` along. A node with one
branch is an open end: a fixed boundary circle. At a node with k >= 2 branches the legs are
ordered cyclically about a node axis; every leg's end profile is split at the two poles
(on the axis) into two arcs of sides/2 edges, and each arc is glued to the facing arc of the
neighbouring leg. No faces are added: the poles get valence 2k, every other vertex stays
regular (valence 4), and strips along one leg continue into its two neighbours.

Placement (fair also at non-planar, e.g. tetrahedral, nodes): each pole sits on the axis where
the tubes leaning its way meet (``radius / sin(angle to axis)`` out), each arc follows the seam
of its two tubes through their crotch, and finally the junction rings and the next ring of
every leg are put at the average of their neighbours (one Laplace solve, tubes held).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from occa_build.geometry.curves import Base, BoundaryCurve, perpendicular
from occa_build.geometry.quadmesh import QuadMesh


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def node_axis(directions: np.ndarray) -> np.ndarray:
    """Default pole axis of a node: the direction the legs are most perpendicular to."""
    if len(directions) == 2:
        c = np.cross(directions[0], directions[1])
        axis = perpendicular(directions[0]) if np.linalg.norm(c) < 1e-9 else _unit(c)
    else:
        axis = np.linalg.svd(directions)[2][-1]
    k = int(np.argmax(np.round(np.abs(axis), 9)))  # ties (symmetric nodes) go to the first axis on every machine
    return axis if axis[k] > 0 else -axis


def _seam_arcs(u: np.ndarray, n: np.ndarray, radius: float, half: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Junction poles and the seam arcs between cyclically adjacent legs, relative to the node.

    ``u`` (k, 3) are unit leg directions in cyclic order about the unit axis ``n``. A pole sits
    on the axis where the tubes of the legs leaning its way meet, ``radius / sin(leg, axis)``
    out (the crotch of two legs that only meet there). The arc between legs i and i + 1 runs
    from the + pole through their crotch ``radius / sin(angle / 2)`` along their bisector to
    the - pole as two conjugate-diameter ellipse quarters (exactly the seam ellipse of two
    cylinders for a planar star); each has ``half - 1`` interior points.
    """
    k = len(u)
    cn = u @ n
    dist = radius / np.sqrt(np.maximum(1.0 - cn**2, 1e-12))
    up = dist[cn > 1e-9].mean() if np.any(cn > 1e-9) else dist.mean()
    down = dist[cn < -1e-9].mean() if np.any(cn < -1e-9) else dist.mean()
    a_top, a_bottom = up * n, -down * n
    g1 = _unit(u[0] - cn[0] * n)
    g2 = np.cross(n, g1)
    az = np.arctan2(u @ g2, u @ g1) % (2.0 * np.pi)
    tau = 2.0 * np.arange(1, half) / half
    arcs = []
    for i in range(k):
        j = (i + 1) % k
        mid = az[i] + 0.5 * ((az[j] - az[i]) % (2.0 * np.pi) or 2.0 * np.pi)
        w = np.cos(mid) * g1 + np.sin(mid) * g2
        s = u[i] + u[j]
        m = _unit(s) if np.linalg.norm(s - (s @ n) * n) > 0.2 and s @ w > 0 else w
        cosang = float(np.clip(u[i] @ u[j], -1.0, 1.0))
        crotch = radius / np.sin(0.5 * np.arccos(cosang)) * m
        first = np.minimum(tau, 1.0)[:, None] * 0.5 * np.pi
        second = np.maximum(tau - 1.0, 0.0)[:, None] * 0.5 * np.pi
        pts = np.where(
            tau[:, None] <= 1.0,
            np.cos(first) * a_top + np.sin(first) * crotch,
            np.cos(second) * crotch + np.sin(second) * a_bottom,
        )
        arcs.append(pts)
    return a_top, a_bottom, arcs


def _fair_junctions(vertices: np.ndarray, faces: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Vertices with ``free`` (junction rings and their neighbour rings) moved to the average of
    their edge neighbours, everything else held: one sparse Laplace solve (a fair blend)."""
    if not free.size:
        return vertices
    n = len(vertices)
    he = np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)
    adj = sp.coo_matrix((np.ones(len(he)), (he[:, 0], he[:, 1])), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    lap = (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()
    held = np.setdiff1d(np.arange(n), free)
    out = vertices.copy()
    out[free] = spla.spsolve(lap[free][:, free].tocsc(), -(lap[free][:, held] @ vertices[held]))
    return out


def pipe_network(
    nodes: np.ndarray,
    branches: Sequence[tuple[int, int]],
    radius: float,
    sides: int = 8,
    segments: int = 4,
    node_axes: np.ndarray | None = None,
    hoops: bool = False,
    branch_segments: Sequence[int] | None = None,
) -> Base:
    """Quad tubes of ``radius`` along ``branches`` (node index pairs), open ends fixed.

    ``hoops``: also hold the middle ring of every branch between two junctions as a fixed circle
    (a structural hoop, like the closed inner strips; needs an even ``segments``). A tube between
    two junctions has no boundary of its own and pinches when it is long for its radius, as a
    catenoid does past h/R = 1.3255; a hoop halves the unsupported length.

    ``branch_segments`` optionally gives each branch its own number of quads along (default
    ``segments`` for all), e.g. fewer on short stubs.

    ``node_axes`` (N, 3) optionally sets each junction's pole axis (zero rows = automatic:
    the legs' least-squares normal). On an open end it gives the axis of the junction the
    branch would meet beyond it: the stub then twists half way to it, so the open ring is the
    middle ring of the whole branch and patches cut there join vertex to vertex. Faces: edge 0/2 around the tube, 1/3 along it; outward
    normals. Raises ValueError for odd ``sides``, unused or duplicate nodes/branches, legs
    parallel to their node axis, or branches too short for the radius.
    """
    nodes = np.asarray(nodes, np.float64).reshape(-1, 3)
    br = np.asarray(branches, np.int64).reshape(-1, 2)
    if sides < 4 or sides % 2:
        raise ValueError(f"sides must be even and >= 4, got {sides}")
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    if hoops and segments % 2:
        raise ValueError(f"hoops need an even number of segments, got {segments}")
    seg = np.full(len(br), segments, np.int64) if branch_segments is None else np.asarray(branch_segments, np.int64)
    if seg.shape != (len(br),) or np.any(seg < 1):
        raise ValueError("branch_segments needs one count >= 1 per branch")
    if radius <= 0:
        raise ValueError("radius must be positive")
    if br.size and (br.min() < 0 or br.max() >= len(nodes)):
        raise ValueError("branch refers to a node that does not exist")
    if np.any(br[:, 0] == br[:, 1]):
        raise ValueError(f"branch {int(np.flatnonzero(br[:, 0] == br[:, 1])[0])} joins a node to itself")
    if len(np.unique(np.sort(br, axis=1), axis=0)) != len(br):
        raise ValueError("two branches join the same pair of nodes")
    degree = np.bincount(br.reshape(-1), minlength=len(nodes))
    if np.any(degree == 0):
        raise ValueError(f"node {int(np.flatnonzero(degree == 0)[0])} has no branch")
    lengths = np.linalg.norm(nodes[br[:, 1]] - nodes[br[:, 0]], axis=1)
    if np.any(lengths <= 0):
        raise ValueError(f"branch {int(np.flatnonzero(lengths <= 0)[0])} has zero length")
    half = sides // 2

    verts: list[np.ndarray] = []
    count = 0

    def add(p: np.ndarray) -> np.ndarray:
        nonlocal count
        p = np.asarray(p, np.float64).reshape(-1, 3)
        verts.append(p)
        idx = np.arange(count, count + len(p))
        count += len(p)
        return idx

    axes: dict[int, np.ndarray] = {}
    station: dict[tuple[int, int], float] = {}
    end_ring: dict[tuple[int, int], np.ndarray] = {}
    for c in np.flatnonzero(degree >= 2).tolist():
        legs = [(b, 0) for b in np.flatnonzero(br[:, 0] == c)] + [(b, 1) for b in np.flatnonzero(br[:, 1] == c)]
        legs.sort()
        u = _unit(np.array([nodes[br[b, 1 - e]] - nodes[c] for b, e in legs]))
        given = None if node_axes is None else np.asarray(node_axes, float)[c]
        n = node_axis(u) if given is None or not np.any(given) else _unit(given)
        if np.any(np.abs(u @ n) > 0.95):
            raise ValueError(f"node {c}: a branch runs (almost) along the node axis; give node_axes for it")
        axes[c] = n
        g1 = _unit(u[0] - (u[0] @ n) * n)
        g2 = np.cross(n, g1)
        proj = u - np.outer(u @ n, n)
        order = np.lexsort((np.arange(len(legs)), np.round(np.arctan2(proj @ g2, proj @ g1) % (2 * np.pi), 12)))
        legs = [legs[k] for k in order]
        u = u[order]
        cosang = np.clip(u @ u.T, -1.0, 1.0)
        np.fill_diagonal(cosang, -1.0)
        theta = np.arccos(cosang.max(axis=1))
        t = radius / np.tan(theta / 2.0)
        k = len(legs)
        rel_p, rel_m, rel_arcs = _seam_arcs(u, n, radius, half)
        pole_p = add(nodes[c] + rel_p)[0]
        pole_m = add(nodes[c] + rel_m)[0]
        arcs = [np.concatenate([[pole_p], add(nodes[c] + a), [pole_m]]) for a in rel_arcs]
        for i, (b, e) in enumerate(legs):
            inc, dec = arcs[(i - 1) % k], arcs[i]
            if e == 0:
                ring = np.concatenate([inc[:-1], dec[::-1][:-1]])
            else:
                ring = np.concatenate([dec[:-1], inc[::-1][:-1]])
            end_ring[(int(b), e)] = ring
            station[(int(b), e)] = float(t[i])

    faces, curves, fixed_idx = [], [], []
    junction_rings: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    for b, (i, j) in enumerate(br.tolist()):
        length = lengths[b]
        segments = int(seg[b])
        if hoops and segments % 2 and i in axes and j in axes:
            raise ValueError(f"branch {b}: hoops need an even number of segments, got {segments}")
        u = (nodes[j] - nodes[i]) / length
        f1 = perpendicular(u)
        f2 = np.cross(u, f1)

        def angle(v: np.ndarray) -> float:
            return float(np.arctan2(v @ f2, v @ f1))

        psi_i = angle(axes[i]) if i in axes else 0.0
        step = 2.0 * np.pi / sides
        beyond = None if node_axes is None or j in axes or i not in axes else np.asarray(node_axes, float)[j]
        if j in axes:
            delta = (angle(axes[j]) - psi_i) % (2.0 * np.pi)
            q_j = int(np.round(delta / step)) % sides
            twist = (delta - q_j * step + np.pi) % (2.0 * np.pi) - np.pi
        elif beyond is not None and np.any(beyond):
            delta = (angle(_unit(beyond)) - psi_i) % (2.0 * np.pi)
            q_j = 0
            twist = 0.5 * ((delta - np.round(delta / step) * step + np.pi) % (2.0 * np.pi) - np.pi)
        else:
            q_j, twist = 0, 0.0
        t0 = station.get((b, 0), 0.0)
        t1 = length - station.get((b, 1), 0.0)
        if t1 - t0 <= 1e-9 * length:
            raise ValueError(
                f"branch {b} ({i}-{j}) is too short for radius {radius:g}: the junctions at its ends "
                "overlap; lengthen it or use a smaller radius"
            )
        rings = []
        for k in range(segments + 1):
            if k == 0 and (b, 0) in end_ring:
                rings.append(end_ring[(b, 0)])
                continue
            if k == segments and (b, 1) in end_ring:
                rings.append(np.roll(end_ring[(b, 1)], q_j))
                continue
            s = k / segments
            ang = psi_i + step * np.arange(sides) + s * twist
            centre = nodes[i] + (t0 + (t1 - t0) * s) * u
            idx = add(centre + radius * (np.outer(np.cos(ang), f1) + np.outer(np.sin(ang), f2)))
            rings.append(idx)
            hoop = hoops and k == segments // 2 and i in axes and j in axes
            if k in (0, segments) or hoop:
                fixed_idx.append(idx)
                curves.append(BoundaryCurve("circle", idx, centre=centre, normal=u, radius=radius))
        if (b, 0) in end_ring:
            junction_rings[(b, 0)] = (rings[0], rings[min(1, segments)])
        if (b, 1) in end_ring:
            junction_rings[(b, 1)] = (rings[-1], rings[max(segments - 1, 0)])
        r = np.stack(rings)
        q = np.arange(sides)
        a, a1 = r[:-1][:, q], r[:-1][:, (q + 1) % sides]
        c1, c0 = r[1:][:, (q + 1) % sides], r[1:][:, q]
        faces.append(np.stack([a, a1, c1, c0], axis=-1).reshape(-1, 4))
    vertices = np.concatenate(verts)
    fixed = np.zeros(len(vertices), bool)
    if fixed_idx:
        fixed[np.concatenate(fixed_idx)] = True
    faces_all = np.concatenate(faces)
    near = np.concatenate([np.concatenate(v) for v in junction_rings.values()]) if junction_rings else np.zeros(0, np.int64)
    vertices = _fair_junctions(vertices, faces_all, np.setdiff1d(near, np.flatnonzero(fixed)))
    return Base(QuadMesh(vertices, faces_all, fixed), tuple(curves))
