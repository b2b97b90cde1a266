"""Known truth of a Scene: exact image points of every visible disc centre and camera.json.

A target is visible in an image where its surface faces the camera, its disc centre lies
within the field of view and the model's valid range, inside the radius where the distortion
polynomial folds (scene.fold_radius_mm), and it projects onto the sensor.
"""

import numpy as np

from pipeline.camera import (
    PARAM_INDEX,
    PARAM_NAMES,
    get_projection,
    incidence_angle,
    object_to_camera,
)
from pipeline.io import Observations

RIM_SAMPLES = 16  # points on the disc's rim for its image diameter
VARYING = ("c", "x0", "y0")  # parameters that differ per image when camera.drift is on


def _visible(scene, index):
    """Per target: image point (N, 2) px, visible mask, incidence (rad), camera-frame points."""
    station, cam, t = scene.stations[index], scene.camera(index), scene.targets
    p_cam = object_to_camera(t.centre_m, station.exterior)
    uv, on_sensor = cam.project_px(p_cam)
    alpha = incidence_angle(p_cam)
    facing = np.einsum("ij,ij->i", station.position_m - t.centre_m, t.normal) > 0
    with np.errstate(invalid="ignore", over="ignore"):
        unfolded = get_projection(cam.model).radius(alpha, cam.params[0]) <= scene.fold_radius_mm
    return uv, on_sensor & facing & (alpha <= scene.fov_half_rad) & unfolded, alpha


def disc_diameters_px(scene, index, which):
    """Mean and smallest image diameter (px) of the discs `which`, from RIM_SAMPLES rim points."""
    t, station, cam = scene.targets, scene.stations[index], scene.camera(index)
    phi = np.linspace(0.0, 2 * np.pi, RIM_SAMPLES, endpoint=False)
    radius = scene.config.targets.dot_diameter_m / 2
    offsets = radius * (np.cos(phi)[:, None, None] * t.u_axis[which]
                        + np.sin(phi)[:, None, None] * t.v_axis[which])
    xy, _ = cam.project_mm(object_to_camera(t.centre_m[which] + offsets, station.exterior))
    uv = cam.mm_to_px(xy)
    half = RIM_SAMPLES // 2
    across = np.linalg.norm(uv[:half] - uv[half:], axis=-1)  # (half, n)
    return across.mean(axis=0), across.min(axis=0)


def truth_observations(scene):
    """Observations of every visible disc centre, with extra columns incidence_deg,
    diameter_px (mean image diameter) and minor_px (smallest), as strings like a reader's."""
    images, ids, uv_all, inc, mean_d, minor_d = [], [], [], [], [], []
    for index, station in enumerate(scene.stations):
        uv, visible, alpha = _visible(scene, index)
        which = np.flatnonzero(visible)
        diameter, minor = disc_diameters_px(scene, index, which)
        images += [station.name] * len(which)
        ids += [scene.targets.ids[j] for j in which]
        uv_all.append(uv[which])
        inc += list(np.degrees(alpha[which]))
        mean_d += list(diameter)
        minor_d += list(minor)
    uv_px = np.concatenate(uv_all) if uv_all else np.zeros((0, 2))
    extra = {"incidence_deg": [repr(float(a)) for a in inc],
             "diameter_px": [repr(float(a)) for a in mean_d],
             "minor_px": [repr(float(a)) for a in minor_d]}
    return Observations(tuple(images), tuple(ids), uv_px, np.full_like(uv_px, np.nan), extra)


def camera_truth(scene):
    """The truth/camera.json mapping (docs/conventions.md, Files) plus the renderer's optics."""
    cfg = scene.config
    drift = cfg.camera.drift
    images = {}
    for station, params in zip(scene.stations, scene.image_params):
        entry = dict(zip(("X0", "Y0", "Z0"), map(float, station.position_m)))
        entry.update(zip(("omega", "phi", "kappa"), map(float, station.angles_gon)))
        if drift:
            entry["parameters"] = {n: float(params[PARAM_INDEX[n]]) for n in VARYING}
        images[station.name] = entry
    return {
        "model": cfg.camera.model,
        "width_px": cfg.camera.width_px,
        "height_px": cfg.camera.height_px,
        "pixel_size_mm": cfg.camera.pixel_size_mm,
        "parameters": {n: float(v) for n, v in zip(PARAM_NAMES, scene.params)},
        "images": images,
        "field_of_view_deg": cfg.camera.field_of_view_deg,
        "chromatic_aberration": {"red_c_scale": 1 + cfg.render.chromatic_aberration,
                                 "blue_c_scale": 1 - cfg.render.chromatic_aberration},
        "dot_diameter_m": cfg.targets.dot_diameter_m,
    }
