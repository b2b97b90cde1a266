"""Read-only access to a results.json dict (SPEC section 4) as numpy arrays."""

import numpy as np

from pipeline.camera import EXTERIOR_NAMES, PARAM_NAMES, Camera, gon_to_rad, object_to_camera


def camera_params(results, image=None):
    """(10,) parameters of `image` (per-image values override the common ones)."""
    values = {name: entry["value"] for name, entry in results["interior"]["common"].items()}
    if image is not None:
        per_image = results["interior"].get("per_image", {}).get(image, {})
        values.update({name: entry["value"] for name, entry in per_image.items()})
    return np.array([values.get(name, 0.0) for name in PARAM_NAMES], dtype=float)


def camera(results, image=None):
    info = results["camera"]
    return Camera(info["model"], int(info["width_px"]), int(info["height_px"]),
                  float(info["pixel_size_mm"]), camera_params(results, image))


def exterior(results, image):
    """(6,) exterior orientation of `image` in metres and radians."""
    entry = results["images"][image]
    values = np.array([entry[name]["value"] for name in EXTERIOR_NAMES], dtype=float)
    values[3:] = gon_to_rad(values[3:])
    return values


def points(results):
    """(ids, xyz (N, 3) m, std (N, 3) m, roles) of the adjusted object points."""
    ids = tuple(results["points"])
    xyz = np.array([[results["points"][i][k]["value"] for k in "XYZ"] for i in ids], float)
    std = np.array([[results["points"][i][k]["std"] for k in "XYZ"] for i in ids], float)
    roles = tuple(results["points"][i].get("role", "tie") for i in ids)
    return ids, xyz.reshape(-1, 3), std.reshape(-1, 3), roles


def observation_rays(results, observations):
    """Geometry of the observations whose image and point the results hold.

    Returns (known (N,) mask over the observations, camera-frame points (M, 3), camera
    parameters (M, 10)) for the M known ones, in observation order.
    """
    ids, xyz, _, _ = points(results)
    index = {pid: i for i, pid in enumerate(ids)}
    known = np.array([img in results["images"] and pid in index
                      for img, pid in zip(observations.images, observations.ids)], dtype=bool)
    names = [img for img, k in zip(observations.images, known) if k]
    point_idx = [index[pid] for pid, k in zip(observations.ids, known) if k]
    exteriors = {name: exterior(results, name) for name in results["images"]}
    params = {name: camera_params(results, name) for name in results["images"]}
    ext = np.array([exteriors[n] for n in names], dtype=float).reshape(-1, 6)
    p_cam = object_to_camera(xyz[point_idx].reshape(-1, 3), ext)
    return known, p_cam, np.array([params[n] for n in names], dtype=float).reshape(-1, 10)


def parameter_rows(results, image=None):
    """(name, value, std, estimated) for the ten camera parameters."""
    source = results["interior"]["common"]
    if image is not None:
        source = {**source, **results["interior"].get("per_image", {}).get(image, {})}
    return [(name, source[name]["value"], source[name]["std"], source[name]["std"] > 0)
            for name in PARAM_NAMES if name in source]
