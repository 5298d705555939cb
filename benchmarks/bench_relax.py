"""Relaxation of a ~100k-vertex catenoid: occa_build vs a libigl Pinkall-Polthier loop.

Both start from the same cylinder between the rings R = 1, h = 1 and stop at the same residual
(max |H| * sqrt(area) over free vertices, measured by occa_build on each iterate). libigl runs
``cotmatrix`` + ``min_quad_with_fixed`` on the quads split along both diagonals; its row is
skipped with a message when ``igl`` is not installed (``pip install libigl``).
Run: ``python benchmarks/bench_relax.py [around along]``.
"""

from __future__ import annotations

import sys
import time

import occa_build  # noqa: F401  (first: pins the arithmetic before numpy loads, as the build does)
import numpy as np
from scipy.optimize import brentq

from occa_build.geometry.laplacian import cotan_laplacian, laplacian_pattern, quad_triangles
from occa_build.geometry.relax import _curvature, relax_minimal
from occa_build.geometry.topologies import catenoid

TOL = 1e-6


def neck_radius(radius: float = 1.0, separation: float = 1.0) -> float:
    """Stable catenoid neck: the large root of a cosh(h / 2a) = R."""
    t0 = brentq(lambda t: t * np.tanh(t) - 1.0, 0.5, 2.0)
    return brentq(lambda a: a * np.cosh(separation / (2 * a)) - radius, separation / (2 * t0), radius)


def neck_error(x: np.ndarray) -> float:
    """Relative error of the mean radius of the z = 0 ring."""
    r = np.hypot(x[:, 0], x[:, 1])[np.abs(x[:, 2]) < 1e-9]
    a = neck_radius()
    return abs(r.mean() - a) / a


def residual(x: np.ndarray, faces: np.ndarray, free: np.ndarray, pattern) -> float:
    """max |H| * sqrt(area) over free vertices."""
    return float(_curvature(cotan_laplacian(pattern, x), x, faces, free)[0].max())


def run_libigl(mesh, max_iterations: int = 30) -> tuple[np.ndarray, int, float] | None:
    """Plain Pinkall-Polthier with libigl: x <- argmin Dirichlet(x) on the current surface."""
    try:
        import igl
    except ImportError:
        return None
    tri = np.ascontiguousarray(quad_triangles(mesh.faces), dtype=np.int64)
    b = np.flatnonzero(mesh.fixed).astype(np.int64)
    pattern = laplacian_pattern(mesh.faces, mesh.n_vertices)
    x = mesh.vertices.copy()
    free = ~mesh.fixed
    empty = np.zeros((0, x.shape[0]))
    for it in range(1, max_iterations + 1):
        L = igl.cotmatrix(x, tri)
        out = igl.min_quad_with_fixed(-L, np.zeros_like(x), b, x[b], empty, np.zeros((0, 3)), True)
        x = np.asarray(out[1] if isinstance(out, tuple) else out)
        res = residual(x, mesh.faces, free, pattern)
        if res < TOL:
            return x, it, res
    return x, max_iterations, res


def main(around: int = 448, along: int = 224) -> None:
    mesh = catenoid(1.0, 1.0, around, along).mesh
    print(f"catenoid R = 1, h = 1: {around} x {along} quads, {mesh.n_vertices:,} vertices, tol {TOL:g}")
    rows = []
    t = time.perf_counter()
    x, info = relax_minimal(mesh, tol=TOL)
    rows.append(("occa_build relax_minimal", time.perf_counter() - t, info.iterations, info.max_curvature, neck_error(x)))
    t = time.perf_counter()
    out = run_libigl(mesh)
    if out is None:
        print("libigl not installed (pip install libigl): its row is skipped")
    else:
        xi, its, res = out
        rows.append(("libigl cotmatrix + min_quad_with_fixed", time.perf_counter() - t, its, res, neck_error(xi)))
    print(f"{'solver':40s} {'seconds':>8s} {'iters':>6s} {'residual':>10s} {'neck err':>10s}")
    for name, sec, its, res, err in rows:
        print(f"{name:40s} {sec:8.2f} {its:6d} {res:10.2e} {err:10.2e}")


if __name__ == "__main__":
    main(*[int(a) for a in sys.argv[1:3]])
