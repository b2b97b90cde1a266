"""A synthetic ChArUco block (synth `charuco:`, docs/charuco.md): one board moved in front of
the lens, one pose per image, rendered by inverse mapping through the truth camera.

The object frame is the board's (pipeline.detect.charuco_board): camera poses are given in it.
Per pixel: the green-channel ray of the truth camera meets the board plane, and the printed
reflectance is sampled there; pixels whose 3 x 3 footprint samples (through the local affine
map pixel -> board, from central differences) disagree are averaged over supersample^2
sub-samples. The board's plane beyond its white margin has the `background` reflectance;
rays that miss the plane, and everything beyond the field of view, are dark. One grey for
all three channels (no chromatic aberration: the detector reads green). The sensor (blur,
noise, sRGB) is sensor.py's.

    images/view_00.png ...   truth/observations.csv (every visible corner: exact projection,
    incidence_deg, obliquity_deg, square_px), truth/camera.json, truth/reference.csv (the
    board layout), config.yaml (`fisheye run` with targets.charuco, no reference).
"""

import time
from pathlib import Path

import numpy as np
import yaml

from pipeline.camera import (
    PARAM_NAMES,
    Camera,
    angles_from_matrix,
    incidence_angle,
    parameter_vector,
    rad_to_gon,
)
from pipeline.config import RunConfig, build, to_dict
from pipeline.detect.charuco_board import Board
from pipeline.io import Observations, atomic_write, write_json, write_observations, write_reference
from pipeline.synth.scene import truth_principal_distance
from pipeline.synth.sensor import expose, image_path, quantise, write_image

EXTRA_COLUMNS = ("incidence_deg", "obliquity_deg", "square_px")
GOLDEN_ANGLE_DEG = 137.50776405003785
ROWS_PER_CHUNK = 64


def truth_camera(cfg):
    cam = cfg.camera
    values = {n: getattr(cam, n) for n in PARAM_NAMES if n != "c"}
    params = parameter_vector(values, c=truth_principal_distance(cam))
    return Camera(cam.model, cam.width_px, cam.height_px, cam.pixel_size_mm, params)


def _unit(v):
    return v / np.linalg.norm(v)


def board_poses(cfg, board):
    """(n, 3, 3) board axes in the camera frame (columns x_b, y_b, z_b) and (n, 3) board
    origins in the camera frame: p_cam = origin + axes @ p_board."""
    views, rng = cfg.charuco, np.random.default_rng([cfg.seed, 7])
    n = views.views
    size = np.array([board.cfg.squares_x, board.cfg.squares_y]) * board.cfg.square_m
    axes, origins = np.zeros((n, 3, 3)), np.zeros((n, 3))
    for k in range(n):
        alpha = np.radians(views.max_incidence_deg * np.sqrt((k + 0.5) / n))
        azimuth = np.radians(GOLDEN_ANGLE_DEG * k)
        d = np.array([np.sin(alpha) * np.cos(azimuth), np.sin(alpha) * np.sin(azimuth),
                      -np.cos(alpha)])
        dist = views.distance_m * (1 + views.distance_spread * rng.uniform(-1, 1))
        # z_b (into the board, away from the camera) is the line of sight tilted about a
        # random axis across it; the printed face then faces the camera.
        across = _unit(np.cross(d, rng.normal(size=3)))
        tilt = np.radians(views.max_tilt_deg) * rng.uniform(0.3, 1.0)
        z_b = np.cos(tilt) * d + np.sin(tilt) * np.cross(across, d)
        x_b = _unit(np.cross(z_b, rng.normal(size=3)))
        y_b = np.cross(z_b, x_b)
        axes[k] = np.stack([x_b, y_b, z_b], -1)
        origins[k] = dist * d - axes[k][:, :2] @ (size / 2)
    return axes, origins


def exterior_in_board(axes, origin):
    """(X0 (3,) m, omega/phi/kappa (3,) rad) of the camera in the board frame."""
    rotation = axes.T  # camera -> board: X = X0 + R x
    return -axes.T @ origin, angles_from_matrix(rotation)


def _board_xy(camera, axes, origin, uv, fov_half):
    """Board-frame (x, y) m of the rays of pixels uv (..., 2); NaN where none meets the board
    in front of the camera within the field of view."""
    ray, ok = camera.unproject_px(uv)
    ok &= incidence_angle(ray) <= fov_half
    z_b = axes[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (origin @ z_b) / (ray @ z_b)
        hit = t[..., None] * ray - origin
        xy = np.stack([hit @ axes[:, 0], hit @ axes[:, 1]], -1)
    return np.where((ok & (t > 0))[..., None], xy, np.nan), ray


def render_view(cfg, board, camera, axes, origin):
    """Linear radiance (H, W) float32 of one view (module docstring)."""
    w, h = camera.width_px, camera.height_px
    fov_half = np.radians(cfg.camera.field_of_view_deg / 2)
    background, k_vig = cfg.charuco.background, cfg.render.vignetting
    n_sub = cfg.render.supersample
    sub = (np.arange(n_sub) + 0.5) / n_sub - 0.5
    sc, sr = [g.ravel() for g in np.meshgrid(sub, sub)]
    test = np.array([-0.5, 0.0, 0.5])
    tc, tr = [g.ravel() for g in np.meshgrid(test, test)]
    out = np.zeros((h, w), np.float32)
    for r0 in range(0, h, ROWS_PER_CHUNK):
        r1 = min(r0 + ROWS_PER_CHUNK, h)
        cols, rows = np.meshgrid(np.arange(-1, w + 1, dtype=float),
                                 np.arange(r0 - 1, r1 + 1, dtype=float))
        xy, ray = _board_xy(camera, axes, origin, np.stack([cols, rows], -1), fov_half)
        inner = xy[1:-1, 1:-1]
        d_col = (xy[1:-1, 2:] - xy[1:-1, :-2]) / 2
        d_row = (xy[2:, 1:-1] - xy[:-2, 1:-1]) / 2
        seen = np.isfinite(inner).all(-1) & np.isfinite(d_col).all(-1) & \
            np.isfinite(d_row).all(-1)
        value = np.zeros(inner.shape[:2])
        p, dc, dr = inner[seen], d_col[seen], d_row[seen]
        samples = p[:, None] + dc[:, None] * tc[:, None] + dr[:, None] * tr[:, None]
        tested = board.reflectance(samples, background=background)
        mixed = np.ptp(tested, axis=1) > 0
        v = tested[:, 4].copy()
        if mixed.any():
            fine = p[mixed, None] + dc[mixed, None] * sc[:, None] + dr[mixed, None] * sr[:, None]
            v[mixed] = board.reflectance(fine, background=background).mean(axis=1)
        value[seen] = v
        alpha = incidence_angle(ray[1:-1, 1:-1])
        vignetting = np.cos(np.minimum(k_vig * alpha, np.pi / 2)) ** 4
        out[r0:r1] = np.where(alpha <= fov_half, value * vignetting, 0.0)
    return out


def truth_corners(cfg, board, camera, axes, origins, names):
    """Observations of every visible corner (exact projections) with EXTRA_COLUMNS."""
    fov_half = np.radians(cfg.camera.field_of_view_deg / 2)
    images, ids, uv_all, extra = [], [], [], {c: [] for c in EXTRA_COLUMNS}
    step = board.cfg.square_m / 2
    for name, ax, org in zip(names, axes, origins):
        p = org + board.corners_m @ ax.T
        uv, ok = camera.project_px(p)
        alpha = incidence_angle(p)
        ok &= alpha <= fov_half
        cos_obl = np.abs(_unit_rows(p) @ ax[:, 2])
        near = [camera.project_px(org + (board.corners_m + e) @ ax.T)[0]
                for e in (np.array([step, 0, 0]), np.array([0, step, 0]))]
        square = 2 * np.minimum(*[np.linalg.norm(q - uv, axis=-1) for q in near])
        pick = np.flatnonzero(ok)
        images += [name] * len(pick)
        ids += [board.ids[j] for j in pick]
        uv_all.append(uv[pick])
        for col, val in zip(EXTRA_COLUMNS, (np.degrees(alpha), np.degrees(np.arccos(cos_obl)),
                                            square)):
            extra[col] += [repr(float(x)) for x in val[pick]]
    uv = np.concatenate(uv_all) if uv_all else np.zeros((0, 2))
    return Observations(tuple(images), tuple(ids), uv, np.full_like(uv, np.nan), extra)


def _unit_rows(p):
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def camera_json(cfg, camera, axes, origins, names):
    images = {}
    for name, ax, org in zip(names, axes, origins):
        centre, angles = exterior_in_board(ax, org)
        images[name] = {**dict(zip(("X0", "Y0", "Z0"), map(float, centre))),
                        **dict(zip(("omega", "phi", "kappa"), map(float, rad_to_gon(angles))))}
    return {"model": camera.model, "width_px": camera.width_px, "height_px": camera.height_px,
            "pixel_size_mm": camera.pixel_size_mm, "parameters": camera.parameter_dict(),
            "images": images, "field_of_view_deg": cfg.camera.field_of_view_deg,
            "frame": "board"}


def run_config(cfg, camera):
    data = {"camera": {"width_px": camera.width_px, "height_px": camera.height_px,
                       "pixel_size_mm": camera.pixel_size_mm, "model": camera.model,
                       "c_mm": max(0.5, round(float(camera.params[0]) * 2) / 2)},
            "targets": {"charuco": to_dict(cfg.charuco.board)},
            "input": {"images": "images"},
            "adjustment": {"mode": "bundle"},
            "output": {"dir": "out"}}
    build(RunConfig, data)
    return data


def _write_yaml(path, data, header=""):
    atomic_write(path, lambda f: f.write(header + yaml.safe_dump(data, sort_keys=False)))


def write_charuco_block(cfg, out_dir, *, log=None, views=None):
    """Render the ChArUco block of SynthConfig `cfg` (cfg.charuco set) into out_dir.
    `views`: indices of the views to render (default all; the truth covers all)."""
    out = Path(out_dir)
    board, camera = Board(cfg.charuco.board), truth_camera(cfg)
    axes, origins = board_poses(cfg, board)
    names = tuple(f"view_{k:02d}" for k in range(len(axes)))
    write_observations(out / "truth" / "observations.csv",
                       truth_corners(cfg, board, camera, axes, origins, names), EXTRA_COLUMNS)
    write_json(out / "truth" / "camera.json", camera_json(cfg, camera, axes, origins, names))
    write_reference(out / "truth" / "reference.csv", board.reference())
    _write_yaml(out / "config.yaml", run_config(cfg, camera),
                "# Written by `fisheye synth`: run `fisheye run config.yaml` in this folder.\n")
    synth = {k: v for k, v in to_dict(cfg).items() if k != "output"}
    _write_yaml(out / "truth" / "synth.yaml", synth)
    for k in range(len(axes)) if views is None else views:
        start = time.perf_counter()
        radiance = render_view(cfg, board, camera, axes[k], origins[k])
        rgb = np.repeat(radiance[..., None], 3, axis=-1)
        rng = np.random.default_rng([cfg.seed, 2, k])
        image = quantise(expose(rgb, cfg.render, rng), cfg.render.bit_depth)
        write_image(image_path(out / "images", names[k], cfg.render), image, cfg.render)
        if log:
            log(f"{names[k]}: {camera.width_px} x {camera.height_px} px in "
                f"{time.perf_counter() - start:.1f} s")
    return out
