"""Synthetic photos with exact ground truth: ChArUco board on a table, wire rings, soap film, glare."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from occa_build.opencv import cv2
from .board import BoardSpec, board_bitmap
from .catenoid import neck_radius, profile


@dataclass(frozen=True)
class RingTruth:
    """A wire ring: centre (board frame, mm), unit normal, centre-line radius, wire diameter."""

    centre: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius: float = 60.0
    wire_mm: float = 1.6


@dataclass(frozen=True)
class Conditions:
    """Imaging conditions; defaults are a clean, sharp photo."""

    film: bool = False
    film_alpha: float = 0.09
    glare_blobs: int = 0
    glint: bool = False
    blur: float = 0.6
    noise: float = 0.0
    jpeg_quality: int = 0
    illumination: float = 0.0
    k1: float = 0.0


CONDITIONS = {
    "clean": Conditions(),
    "mild": Conditions(blur=0.8, noise=2.0, jpeg_quality=92),
    "film": Conditions(film=True, glare_blobs=6, glint=True, blur=1.0, noise=4.0, jpeg_quality=85, illumination=0.15),
    "harsh": Conditions(film=True, film_alpha=0.15, glare_blobs=12, glint=True, blur=1.6, noise=7.0, jpeg_quality=72,
                        illumination=0.25),
}


def default_rings(board: BoardSpec, radius: float = 60.0, separation: float = 60.0, z_low: float = 20.0,
                  gap: float = 30.0) -> tuple[RingTruth, RingTruth]:
    """Two equal horizontal coaxial rings behind the board's far edge (a catenoid rig)."""
    axis = (board.width_mm / 2, board.height_mm + gap + radius)
    return (RingTruth((axis[0], axis[1], z_low), radius=radius),
            RingTruth((axis[0], axis[1], z_low + separation), radius=radius))


@dataclass(frozen=True)
class Scene:
    """Everything needed to render one photo deterministically."""

    board: BoardSpec = BoardSpec()
    rings: tuple[RingTruth, ...] = field(default_factory=lambda: default_rings(BoardSpec()))
    conditions: Conditions = Conditions()
    image_size: tuple[int, int] = (1600, 1200)
    focal_px: float = 1500.0
    distance_mm: tuple[float, float] = (520.0, 640.0)
    elevation_deg: tuple[float, float] = (28.0, 42.0)
    azimuth_deg: tuple[float, float] = (-22.0, 22.0)
    roll_deg: tuple[float, float] = (-6.0, 6.0)
    supersample: int = 2
    seed: int = 0


def _look_at(centre: np.ndarray, target: np.ndarray, roll: float) -> tuple[np.ndarray, np.ndarray]:
    fwd = (target - centre) / np.linalg.norm(target - centre)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    c, s = np.cos(roll), np.sin(roll)
    R = np.stack([c * right + s * down, -s * right + c * down, fwd])
    return R, -R @ centre


def _ring_points(ring: RingTruth, n: int) -> np.ndarray:
    n_ = np.asarray(ring.normal, float) / np.linalg.norm(ring.normal)
    a = np.cross(n_, [1.0, 0, 0] if abs(n_[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(n_, a)
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.asarray(ring.centre) + ring.radius * (np.cos(th)[:, None] * a + np.sin(th)[:, None] * b)


def _project(K: np.ndarray, R: np.ndarray, t: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Xc = X @ R.T + t
    uv = Xc @ K.T
    return uv[:, :2] / uv[:, 2:], Xc[:, 2]


def intrinsics(scene: Scene) -> np.ndarray:
    """Camera matrix of the final image, principal point at the image centre."""
    w, h = scene.image_size
    return np.array([[scene.focal_px, 0, (w - 1) / 2], [0, scene.focal_px, (h - 1) / 2], [0, 0, 1.0]])


def sample_pose(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random camera in front of the board with board and rings fully in view and rings off the board."""
    K = intrinsics(scene)
    w, h = scene.image_size
    b = scene.board
    board_c = np.array([b.width_mm / 2, b.height_mm / 2, 0.0])
    target = (board_c + np.mean([r.centre for r in scene.rings], axis=0)) / 2 if scene.rings else board_c
    corners = np.array([[0, 0, 0], [b.width_mm, 0, 0], [b.width_mm, b.height_mm, 0], [0, b.height_mm, 0.0]])
    ring_pts = np.vstack([_ring_points(r, 90) for r in scene.rings]) if scene.rings else np.zeros((0, 3))
    for _ in range(500):
        d, el, az, roll = (rng.uniform(*scene.distance_mm), *np.radians([rng.uniform(*scene.elevation_deg),
                           rng.uniform(*scene.azimuth_deg), rng.uniform(*scene.roll_deg)]))
        C = target + d * np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
        R, t = _look_at(C, target + rng.normal(0, 8, 3), roll)
        bc, _ = _project(K, R, t, corners)
        rp, _ = _project(K, R, t, ring_pts)
        inside = lambda p, m: np.all((p > m) & (p < np.array([w, h]) - m))  # noqa: E731
        poly = bc.astype(np.float32).reshape(-1, 1, 2)
        clear = all(cv2.pointPolygonTest(poly, (float(x), float(y)), True) < -25 for x, y in rp)
        if inside(bc, 25) and inside(rp, 40) and clear:
            return R, t
    raise RuntimeError("no camera pose found that shows board and rings")


def _table(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    h, w = shape
    low = cv2.GaussianBlur(rng.normal(0, 1, (h // 8 + 1, w // 8 + 1)).astype(np.float32), (0, 0), 4)
    low = cv2.resize(low / (low.std() + 1e-9), (w, h), interpolation=cv2.INTER_CUBIC)
    fine = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.2)
    grey = 168 + 6 * low + 2.5 * fine / (fine.std() + 1e-9)
    return np.dstack([grey * 0.96, grey, grey * 1.03])


def _draw_board(canvas: np.ndarray, board: BoardSpec, Ks: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
    """Composite the printed board, warped at twice the canvas resolution and area-averaged (no aliasing)."""
    ppm, margin, up = 10.0, 10.0, 2
    tex = board_bitmap(board, ppm, margin_mm=margin, label_mm=8.0).astype(np.float32)
    tex = 22 + tex * (232 - 22) / 255
    P = np.array([[1.0, 0, 0], [0, -1.0, board.height_mm], [0, 0, 0]])
    G = R @ P
    G[:, 2] += t
    T = np.array([[1 / ppm, 0, 0.5 / ppm - margin], [0, 1 / ppm, 0.5 / ppm - margin], [0, 0, 1]])
    Ku = Ks.copy()
    Ku[:2, :2] *= up
    Ku[:2, 2] = up * Ks[:2, 2] + (up - 1) / 2
    H = Ku @ G @ T
    h, w = canvas.shape[:2]
    img = cv2.warpPerspective(tex, H, (w * up, h * up), flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpPerspective(np.ones_like(tex), H, (w * up, h * up), flags=cv2.INTER_LINEAR, borderValue=0)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_AREA)
    canvas[:] = canvas * (1 - mask[..., None]) + img[..., None]


def _draw_wire(shape: tuple[int, int], rings: tuple[RingTruth, ...], Ks: np.ndarray, R: np.ndarray, t: np.ndarray,
               glint: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wire colour, coverage and depth layers; tubes drawn as depth-sorted discs."""
    col = np.zeros((*shape, 3), np.float32)
    cov = np.zeros(shape, np.float32)
    depth = np.full(shape, np.inf, np.float32)
    f = Ks[0, 0]
    discs = []
    for ring in rings:
        n = int(2 * np.pi * ring.radius * f / 500.0 / 0.3)
        X = _ring_points(ring, n)
        uv, z = _project(Ks, R, t, X)
        rho = 0.5 * ring.wire_mm * f / z
        g_uv, _ = _project(Ks, R, t, X + np.array([0, 0, 0.45 * 0.5 * ring.wire_mm]))
        discs.append(np.column_stack([uv, z, rho, g_uv]))
    d = np.vstack(discs) if discs else np.zeros((0, 6))
    d = d[np.argsort(-d[:, 2])]
    sh = 16
    for u, v, z, rho, gu, gv in d:
        c = (int(round(u * sh)), int(round(v * sh)))
        cv2.circle(col, c, int(round(rho * sh)), (44, 40, 38), -1, cv2.LINE_8, 4)
        cv2.circle(col, c, int(round(0.55 * rho * sh)), (66, 62, 60), -1, cv2.LINE_8, 4)
        cv2.circle(cov, c, int(round(rho * sh)), 1.0, -1, cv2.LINE_8, 4)
        cv2.circle(depth, c, int(round(rho * sh)), float(z), -1, cv2.LINE_8, 4)
    if glint:
        for u, v, z, rho, gu, gv in d:
            cv2.circle(col, (int(round(gu * sh)), int(round(gv * sh))), max(int(round(0.22 * rho * sh)), 4),
                       (238, 240, 242), -1, cv2.LINE_8, 4)
    return col, cov, depth


def _film_hits(scene: Scene, Ks: np.ndarray, R: np.ndarray, t: np.ndarray, shape: tuple[int, int],
               c: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Ray-cast the catenoid: per hit layer (pixel index, depth, colour, alpha), front layer first."""
    lo, hi = sorted(scene.rings[:2], key=lambda r: r.centre[2])
    axis = np.asarray(lo.centre[:2])
    z1, z2 = lo.centre[2], hi.centre[2]
    zm = (z1 + z2) / 2
    pts = np.vstack([_ring_points(r, 180) for r in (lo, hi)])
    uv, _ = _project(Ks, R, t, pts)
    x0, y0 = np.maximum(np.floor(uv.min(0)).astype(int) - 4, 0)
    x1, y1 = np.minimum(np.ceil(uv.max(0)).astype(int) + 4, [shape[1] - 1, shape[0] - 1])
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    idx = (ys * shape[1] + xs).ravel()
    rays = np.column_stack([xs.ravel(), ys.ravel(), np.ones(xs.size)]) @ np.linalg.inv(Ks).T @ R
    C = -R.T @ t
    alpha0 = scene.conditions.film_alpha
    light = np.array([0.3, -0.5, 0.81])
    light /= np.linalg.norm(light)
    layers: list[list[np.ndarray]] = [[], []]
    for s in range(0, len(idx), 40000):
        d = rays[s:s + 40000]
        ta, tb = (z1 - C[2]) / d[:, 2], (z2 - C[2]) / d[:, 2]
        tt = np.linspace(0, 1, 64)[None] * (ta - tb)[:, None] + tb[:, None]
        P = C + tt[..., None] * d[:, None, :]
        rr = np.hypot(P[..., 0] - axis[0], P[..., 1] - axis[1])
        fval = rr - profile(c, P[..., 2], zm)[0]
        sign = np.signbit(fval)
        change = sign[:, 1:] != sign[:, :-1]
        for k in range(2):
            has = change.any(axis=1)
            j = np.argmax(change, axis=1)
            rows = np.nonzero(has)[0]
            jj = j[rows]
            f0, f1 = fval[rows, jj], fval[rows, jj + 1]
            th = tt[rows, jj] + (tt[rows, jj + 1] - tt[rows, jj]) * f0 / (f0 - f1)
            Ph = C + th[:, None] * d[rows]
            rad = Ph[:, :2] - axis
            rn = np.linalg.norm(rad, axis=1)
            _, slope = profile(c, Ph[:, 2], zm)
            N = np.column_stack([rad / rn[:, None], -slope])
            N /= np.linalg.norm(N, axis=1, keepdims=True)
            dv = d[rows] / np.linalg.norm(d[rows], axis=1, keepdims=True)
            cosi = np.abs(np.sum(N * dv, axis=1))
            alpha = np.minimum(alpha0 / np.maximum(cosi, 1e-3), 0.6)
            frac = (Ph[:, 2] - z1) / (z2 - z1)
            phi = np.arctan2(rad[:, 1], rad[:, 0])
            tau = 0.9 + 0.7 * (1 - frac) + 0.12 * np.sin(3 * phi + 7 * frac)
            lam = np.array([0.45, 0.53, 0.65])
            colour = 255 * (0.72 + 0.22 * np.cos(2 * np.pi * tau[:, None] / lam[None]))
            refl = dv - 2 * np.sum(dv * N, axis=1, keepdims=True) * N
            spec = np.clip(refl @ light, 0, 1) ** 40
            colour = colour * (1 - spec[:, None]) + 255 * spec[:, None]
            alpha = np.maximum(alpha, 0.7 * spec)
            depth = (Ph @ R.T + t)[:, 2]
            layers[k].append(np.column_stack([idx[s:s + 40000][rows], depth, colour, alpha]))
            change[rows, jj] = False
    return [np.vstack(L) if L else np.zeros((0, 6)) for L in layers]


def _blend(canvas: np.ndarray, layer: np.ndarray, mask: np.ndarray) -> None:
    flat = canvas.reshape(-1, 3)
    L = layer[mask]
    i = L[:, 0].astype(np.int64)
    a = L[:, 5:6]
    flat[i] = flat[i] * (1 - a) + L[:, 2:5] * a


def _glare(img: np.ndarray, n: int, ring_uv: np.ndarray, rng: np.random.Generator) -> None:
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    for k in range(n):
        cx, cy = ring_uv[rng.integers(len(ring_uv))] if k % 2 == 0 else (rng.uniform(0, w), rng.uniform(0, h))
        sig, amp = rng.uniform(4, 14), rng.uniform(120, 240)
        r = int(4 * sig)
        x0, x1, y0, y1 = max(int(cx) - r, 0), min(int(cx) + r, w), max(int(cy) - r, 0), min(int(cy) + r, h)
        g = amp * np.exp(-((xx[y0:y1, x0:x1] - cx) ** 2 + (yy[y0:y1, x0:x1] - cy) ** 2) / (2 * sig ** 2))
        img[y0:y1, x0:x1] += g[..., None]


def _distort(img: np.ndarray, K: np.ndarray, k1: float) -> np.ndarray:
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    pts = np.column_stack([xx.ravel(), yy.ravel()]).astype(np.float64)
    und = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, np.array([k1, 0, 0, 0, 0.0]), P=K).reshape(h, w, 2)
    return cv2.remap(img, und[..., 0].astype(np.float32), und[..., 1].astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)


def render(scene: Scene) -> tuple[np.ndarray, dict]:
    """BGR uint8 image (after any JPEG round trip) and its ground truth as plain JSON-ready data."""
    rng = np.random.default_rng(scene.seed)
    cond = scene.conditions
    K = intrinsics(scene)
    R, t = sample_pose(scene, rng)
    s = scene.supersample
    Ks = K.copy()
    Ks[:2, :2] *= s
    Ks[:2, 2] = s * K[:2, 2] + (s - 1) / 2
    w, h = scene.image_size
    shape = (h * s, w * s)
    canvas = cv2.resize(_table((h, w), rng), (w * s, h * s), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    _draw_board(canvas, scene.board, Ks, R, t)
    col, cov, depth = _draw_wire(shape, scene.rings, Ks, R, t, cond.glint)
    c = neck_radius(scene.rings[0].radius, scene.rings[1].centre[2] - scene.rings[0].centre[2]) \
        if cond.film and len(scene.rings) >= 2 else None
    hits = _film_hits(scene, Ks, R, t, shape, c) if c else []
    wire_depth = depth.ravel()
    for layer in hits[::-1]:
        _blend(canvas, layer, layer[:, 1] > wire_depth[layer[:, 0].astype(np.int64)])
    canvas = canvas * (1 - cov[..., None]) + col * cov[..., None]
    for layer in hits[::-1]:
        _blend(canvas, layer, layer[:, 1] <= wire_depth[layer[:, 0].astype(np.int64)])
    img = cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA)
    ring_uv = np.vstack([_project(K, R, t, _ring_points(r, 60))[0] for r in scene.rings] + [np.array([[w / 2, h / 2]])])
    _glare(img, cond.glare_blobs, ring_uv, rng)
    if cond.illumination:
        ramp = np.linspace(1 - cond.illumination, 1 + cond.illumination / 2, w, dtype=np.float32)
        img *= (ramp[None, :] * np.linspace(1.03, 0.97, h, dtype=np.float32)[:, None])[..., None]
    if cond.blur:
        img = cv2.GaussianBlur(img, (0, 0), cond.blur)
    if cond.k1:
        img = _distort(img, K, cond.k1)
    if cond.noise:
        img += rng.normal(0, cond.noise, img.shape).astype(np.float32)
    out = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if cond.jpeg_quality:
        out = cv2.imdecode(cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, cond.jpeg_quality])[1], cv2.IMREAD_COLOR)
    return out, ground_truth(scene, K, R, t, c)


def ground_truth(scene: Scene, K: np.ndarray, R: np.ndarray, t: np.ndarray, neck: float | None) -> dict:
    """Plain-data truth: camera, board pose, rings, separations and film neck."""
    rings = [{"centre": list(r.centre), "normal": list(r.normal), "radius": r.radius, "wire_mm": r.wire_mm}
             for r in scene.rings]
    seps = [float(np.linalg.norm(np.subtract(b.centre, a.centre))) for a, b in zip(scene.rings, scene.rings[1:])]
    return {
        "synthetic": True,
        "seed": scene.seed,
        "image_size": list(scene.image_size),
        "K": K.tolist(),
        "dist": [scene.conditions.k1, 0.0, 0.0, 0.0, 0.0],
        "R": R.tolist(),
        "t": t.tolist(),
        "camera_centre": (-R.T @ t).tolist(),
        "board": asdict(scene.board),
        "rings": rings,
        "separations": seps,
        "film_neck_radius": neck,
        "conditions": asdict(scene.conditions),
    }


def scene_for(condition: str, seed: int, **kw) -> Scene:
    """A scene with a named condition preset and random pose from ``seed``."""
    return replace(Scene(), conditions=CONDITIONS[condition], seed=seed, **kw)


def encode(img: np.ndarray, quality: int = 0) -> bytes:
    """PNG bytes (quality 0) or JPEG bytes at ``quality``."""
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality]) if quality else \
        cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    return buf.tobytes()


SAMPLES = (("catenoid_dry_view1", "mild", 1), ("catenoid_dry_view2", "mild", 2), ("catenoid_film_glare", "film", 3))


def write_sample_photos(out_dir, quality: int = 90) -> list[str]:
    """Render the committed sample photos (JPEG) with ground-truth JSON beside each; returns file names."""
    import json
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = []
    for stem, condition, seed in SAMPLES:
        img, gt = render(scene_for(condition, seed))
        gt["condition"] = condition
        (out / f"{stem}.jpg").write_bytes(encode(img, quality))
        (out / f"{stem}.json").write_text(json.dumps(gt, indent=1, sort_keys=True) + "\n")
        names += [f"{stem}.jpg", f"{stem}.json"]
    return names
