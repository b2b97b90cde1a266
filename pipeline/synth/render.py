"""Ray-traced linear radiance of one image of a Scene (before the sensor, see sensor.py).

Per pixel: unproject through the truth camera (Camera.unproject_px, the green channel), derive
the red and blue rays from the same reduced image radius with their own c (the additional
parameters do not depend on c), and intersect the room. The room's faces share one
reflectance, so a ray needs the room's geometry only where it may meet a target: each target
is evaluated inside its projected bounding box, where every pixel's ray meets the target plane
(the room is convex, so a hit inside the target's face is where the ray leaves the room) and
the analytic texture is sampled (texture.py). Pixels beyond the field of view are dark, with
analytic coverage of the image-circle edge.

Work runs in chunks of rows, optionally over a pool of processes; no randomness here, so the
result does not depend on the chunking or the number of processes.
"""

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from pipeline.camera import additional, get_projection, object_to_camera
from pipeline.synth.scene import CHANNELS

ROWS_PER_CHUNK = 32
BOX_SAMPLES = 16  # per side of a target's outline when bounding its image
_SCENE = None  # the Scene of the worker processes


def full_window(scene):
    cam = scene.config.camera
    return (0, 0, cam.width_px, cam.height_px)


def _outline_radius_px(cam, centre, reduced_xy):
    """Largest pixel distance from centre of reduced points (..., 2) after distortion."""
    xy = cam.params[1:3] + reduced_xy + additional.correction(reduced_xy, cam.params)
    return float(np.linalg.norm(cam.mm_to_px(xy) - centre, axis=-1).max()) + 3.0


def image_circle(scene, index):
    """(centre_px, radius_px) bounding every pixel that can see within the field of view and
    the fold radius, with a margin; radius inf where nothing bounds it."""
    cam = scene.camera(index, "red" if scene.config.render.chromatic_aberration else "green")
    projection = get_projection(cam.model)
    centre = cam.mm_to_px(cam.params[1:3])
    azimuth = np.linspace(0.0, 2 * np.pi, 361)
    circle = np.stack([np.cos(azimuth), np.sin(azimuth)], -1)
    radius = np.inf
    alpha = scene.fov_half_rad + np.radians(0.5)
    if projection.valid_incidence(alpha):
        radius = _outline_radius_px(cam, centre, projection.radius(alpha, cam.params[0]) * circle)
    if np.isfinite(scene.fold_radius_mm):
        radius = min(radius, _outline_radius_px(cam, centre, scene.fold_radius_mm * circle))
    return centre, radius


def _unproject(cam, uv, circle):
    """Camera.unproject_px of the pixels inside the image circle; outside: invalid."""
    centre, radius = circle
    inside = np.linalg.norm(uv - centre, axis=-1) <= radius
    ray = np.zeros(uv.shape[:-1] + (3,))
    ray[..., 2] = 1.0  # looking backwards: incidence 180 deg, dark
    ok = np.zeros(uv.shape[:-1], bool)
    if inside.any():
        ray[inside], ok[inside] = cam.unproject_px(uv[inside])
    return ray, ok


class _RayGrid:
    """Rays of a padded pixel grid: per channel incidence and validity, and the azimuth
    shared by all channels. World directions are formed only where asked (target boxes)."""

    def __init__(self, scene, index, uv, circle):
        cam = scene.camera(index)
        projection = get_projection(cam.model)
        ray, ok = _unproject(cam, uv, circle)
        alpha_green = np.arccos(np.clip(-ray[..., 2], -1.0, 1.0))
        radius = projection.radius(alpha_green, cam.params[0])  # reduced radius: c-free
        rho = np.hypot(ray[..., 0], ray[..., 1])
        safe = np.where(rho > 0, rho, 1.0)
        self.azimuth = ray[..., :2] / safe[..., None]
        self.radius = radius
        self.fold_radius_mm = scene.fold_radius_mm
        self.rotation = scene.stations[index].rotation
        self.alpha, self.valid = [], []
        for channel in CHANNELS:
            if channel == "green":
                alpha, reach = alpha_green, ok
            else:
                alpha, reach = projection.incidence(radius, scene.camera(index, channel).params[0])
            self.alpha.append(alpha)
            self.valid.append(ok & reach & projection.valid_incidence(alpha))

    def directions(self, channel_index, region):
        """World ray directions (..., 3) of the grid slice `region` in one channel."""
        alpha = self.alpha[channel_index][region]
        local = np.concatenate([np.sin(alpha)[..., None] * self.azimuth[region],
                                -np.cos(alpha)[..., None]], axis=-1)
        return local @ self.rotation.T


def _central_difference(a):
    """d a / d(column, row) at the inner points of a padded (h + 2, w + 2, k) grid."""
    d_col = (a[1:-1, 2:] - a[1:-1, :-2]) / 2.0
    d_row = (a[2:, 1:-1] - a[:-2, 1:-1]) / 2.0
    return np.stack([d_col, d_row], axis=-1)  # (h, w, k, 2)


def _step(a):
    """Change of `a` per pixel at the inner points of a padded grid (inf where flat).

    Each axis takes the smaller one-sided difference, so a neighbour across an edge of the
    unprojected region (a jump) does not widen the anti-aliasing ramp."""
    with np.errstate(invalid="ignore"):
        inner = a[1:-1, 1:-1]
        d_col = np.minimum(np.abs(a[1:-1, 2:] - inner), np.abs(inner - a[1:-1, :-2]))
        d_row = np.minimum(np.abs(a[2:, 1:-1] - inner), np.abs(inner - a[:-2, 1:-1]))
        step = np.hypot(d_col, d_row)
    return np.where(step > 0, step, np.inf)


def _coverage(limit, value, step):
    """Fraction of each inner pixel where `value` (padded grid) stays below `limit`."""
    with np.errstate(invalid="ignore"):
        cover = np.clip((limit - value[1:-1, 1:-1]) / step + 0.5, 0.0, 1.0)
    return np.where(np.isfinite(cover), cover, 0.0)


def _shading(scene, rays):
    """Per channel: vignetting times image-circle coverage at the inner pixels.

    The incidence step per pixel and the vignetting come from green; the channels differ by
    2e-4 in scale, far below what either could show."""
    alpha_green = rays.alpha[1]
    step = _step(alpha_green)
    k = scene.config.render.vignetting
    vignetting = np.cos(np.minimum(k * alpha_green[1:-1, 1:-1], np.pi / 2)) ** 4
    if np.isfinite(rays.fold_radius_mm):
        vignetting = vignetting * _coverage(rays.fold_radius_mm, rays.radius, _step(rays.radius))
    out = []
    for valid, alpha in zip(rays.valid, rays.alpha):
        coverage = _coverage(scene.fov_half_rad, alpha, step)
        out.append(np.where(valid[1:-1, 1:-1], coverage * vignetting, 0.0))
    return out


def _target_local(scene, j, origin, directions):
    """Target-frame (u, v) in d of rays hitting target j's plane from the room; NaN elsewhere."""
    t = scene.targets
    d = scene.config.targets.dot_diameter_m
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        denom = directions @ t.normal[j]
        dist = ((t.centre_m[j] - origin) @ t.normal[j]) / denom
        hit = origin + dist[..., None] * directions - t.centre_m[j]
        uv = np.stack([hit @ t.u_axis[j], hit @ t.v_axis[j]], -1) / d
    return np.where(((denom < 0) & (dist > 0))[..., None], uv, np.nan)


def _paint_target(scene, j, origin, rays, radiance, shading, rows, cols):
    """Overwrite the pixels of target j (inner slice rows, cols of the chunk) per channel."""
    t, texture, supersample = scene.targets, scene.texture, scene.config.render.supersample
    bits = texture.bits(t.marker_id[j]) if t.coded[j] else None
    u_half, v_min, v_max = texture.extent(bool(t.coded[j]))
    padded = (slice(rows.start, rows.stop + 2), slice(cols.start, cols.stop + 2))
    for ch in range(len(CHANNELS)):
        uv = _target_local(scene, j, origin, rays.directions(ch, padded))
        jac = _central_difference(uv)
        inner = uv[1:-1, 1:-1]
        reach = 0.5 * np.abs(jac).sum(axis=(-2, -1)) + 1e-9
        with np.errstate(invalid="ignore"):
            mask = ((np.abs(inner[..., 0]) <= u_half + reach) & (inner[..., 1] >= v_min - reach)
                    & (inner[..., 1] <= v_max + reach) & np.isfinite(jac).all(axis=(-2, -1)))
        if mask.any():
            value = texture.render(inner[mask], jac[mask], bits, supersample)
            block = radiance[rows, cols, ch]
            block[mask] = value * shading[ch][rows, cols][mask]


def _render_chunk(task):
    index, r0, r1, c0, c1, boxes, circle = task
    scene = _SCENE
    cols, rows = np.meshgrid(np.arange(c0 - 1, c1 + 1, dtype=float),
                             np.arange(r0 - 1, r1 + 1, dtype=float))
    rays = _RayGrid(scene, index, np.stack([cols, rows], -1), circle)
    shading = _shading(scene, rays)
    wall = scene.config.room.reflectance
    radiance = np.stack([wall * s for s in shading], axis=-1)
    origin = scene.stations[index].position_m
    for j, ra, rb, ca, cb in boxes:
        rows_j = slice(max(ra, r0) - r0, min(rb, r1) - r0)
        cols_j = slice(max(ca, c0) - c0, min(cb, c1) - c0)
        if rows_j.stop > rows_j.start and cols_j.stop > cols_j.start:
            _paint_target(scene, j, origin, rays, radiance, shading, rows_j, cols_j)
    return r0, radiance.astype(np.float32)


def target_boxes(scene, index, window):
    """(j, row_start, row_stop, col_start, col_stop) of each target that may show in window."""
    col0, row0, n_cols, n_rows = window
    t, texture, d = scene.targets, scene.texture, scene.config.targets.dot_diameter_m
    station, cam = scene.stations[index], scene.camera(index)
    facing = np.einsum("ij,ij->i", station.position_m - t.centre_m, t.normal)
    s = np.linspace(-1.0, 1.0, BOX_SAMPLES)
    cam_cfg = scene.config.camera
    margin = 3.0 + 2.0 * scene.config.render.chromatic_aberration * np.hypot(
        cam_cfg.width_px, cam_cfg.height_px)
    boxes = []
    # Coded targets first: on a board sheet a coded target's extent (its marker's width)
    # reaches over the squares of the dots beside it, which must be painted over it.
    front = np.flatnonzero(facing > 0)
    for j in front[np.argsort(~t.coded[front], kind="stable")]:
        u_half, v_min, v_max = texture.extent(bool(t.coded[j]))
        u_half, v_mid, v_half = u_half + 0.5, (v_min + v_max) / 2, (v_max - v_min) / 2 + 0.5
        outline = np.concatenate([np.stack([s * u_half, np.full_like(s, v_mid + e * v_half)], -1)
                                  for e in (-1, 1)] +
                                 [np.stack([np.full_like(s, e * u_half), v_mid + s * v_half], -1)
                                  for e in (-1, 1)])
        points = t.centre_m[j] + d * (outline[:, :1] * t.u_axis[j] + outline[:, 1:] * t.v_axis[j])
        xy, valid = cam.project_mm(object_to_camera(points, station.exterior))
        if not valid.any():
            continue
        if valid.all():
            uv = cam.mm_to_px(xy)
            lo = np.floor(uv.min(axis=0) - margin).astype(int)
            hi = np.ceil(uv.max(axis=0) + margin).astype(int) + 1
        else:  # partly outside the model's range: search the whole window
            lo, hi = np.array([col0, row0]), np.array([col0 + n_cols, row0 + n_rows])
        lo = np.maximum(lo, [col0, row0])
        hi = np.minimum(hi, [col0 + n_cols, row0 + n_rows])
        if np.all(hi > lo):
            boxes.append((int(j), int(lo[1]), int(hi[1]), int(lo[0]), int(hi[0])))
    return boxes


def resolve_jobs(jobs):
    return jobs if jobs and jobs > 0 else (os.cpu_count() or 1)


def render_linear(scene, index, window=None, jobs=None):
    """Linear radiance (rows, cols, 3) float32 RGB of image `index` over window
    (col0, row0, n_cols, n_rows) of the sensor (default: all of it)."""
    global _SCENE
    col0, row0, n_cols, n_rows = window or full_window(scene)
    _, _, width, height = full_window(scene)
    if n_cols < 1 or n_rows < 1 or col0 < 0 or row0 < 0 or col0 + n_cols > width or \
            row0 + n_rows > height:
        raise ValueError(f"window {window} must lie within the {width} x {height} px sensor")
    boxes = target_boxes(scene, index, (col0, row0, n_cols, n_rows))
    circle = image_circle(scene, index)
    tasks = []
    for r0 in range(row0, row0 + n_rows, ROWS_PER_CHUNK):
        r1 = min(r0 + ROWS_PER_CHUNK, row0 + n_rows)
        tasks.append((index, r0, r1, col0, col0 + n_cols,
                      [b for b in boxes if b[1] < r1 and b[2] > r0], circle))
    jobs = min(resolve_jobs(jobs if jobs is not None else scene.config.jobs), len(tasks))
    _SCENE = scene
    out = np.empty((n_rows, n_cols, 3), np.float32)
    if jobs > 1:
        # fork: the workers inherit _SCENE instead of unpickling it per task.
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(jobs, mp_context=context) as pool:
            results = pool.map(_render_chunk, tasks)
            for r0, chunk in results:
                out[r0 - row0:r0 - row0 + len(chunk)] = chunk
    else:
        for r0, chunk in map(_render_chunk, tasks):
            out[r0 - row0:r0 - row0 + len(chunk)] = chunk
    return out
