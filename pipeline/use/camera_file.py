"""Load a calibrated camera from results.json, a synth truth/camera.json or our camera file.

Our JSON camera file is the truth/camera.json layout of docs/conventions.md (model, width_px,
height_px, pixel_size_mm, parameters, images: {IMAGE: {"parameters", exterior}}) plus a
"format" tag and, where known, "max_incidence_deg"; so a synth block's truth loads the same way.
Per-image parameters override the common ones for that image (results.json "per_image").
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.camera import EXTERIOR_NAMES, PARAM_NAMES, Camera, gon_to_rad, rad_to_gon
from pipeline.errors import InputError
from pipeline.io import read_json, write_json
from pipeline.results import Results

FORMAT = "fisheye-camera/1"


@dataclass(frozen=True)
class CameraSet:
    """The common camera, per-image cameras where the interior varies, and exteriors.

    exterior: {image: (6,) array (X0, Y0, Z0 [m], omega, phi, kappa [rad])}.
    max_incidence_deg: the calibrated field (largest incidence angle) if the source says so.
    points_m: (N, 3) adjusted object points of a results.json (empty otherwise).
    """

    common: Camera
    per_image: dict = field(default_factory=dict)
    exterior: dict = field(default_factory=dict)
    max_incidence_deg: float | None = None
    points_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def for_image(self, image):
        """The camera of `image` (a file name stem); the common one if it has no own set."""
        return self.per_image.get(image, self.common)


def _need(mapping, key, where):
    if not isinstance(mapping, dict) or key not in mapping:
        raise InputError(f"{where}: missing key {key!r}; expected a results.json "
                         "(docs/conventions.md) or a camera file written by "
                         "`fisheye export --to json`")
    return mapping[key]


def _number(value, where):
    if isinstance(value, dict):
        value = _need(value, "value", where)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _parameters(mapping, where, base=None):
    """{NAME: value or {"value", ...}} -> (10,) array; names absent fall back to `base`."""
    if not isinstance(mapping, dict):
        raise InputError(f"{where}: expected a mapping of camera parameters")
    unknown = sorted(set(mapping) - set(PARAM_NAMES))
    if unknown:
        raise InputError(f"{where}: unknown camera parameter(s) {unknown}; valid: "
                         f"{', '.join(PARAM_NAMES)}")
    vec = np.zeros(len(PARAM_NAMES)) if base is None else np.array(base, float)
    for i, name in enumerate(PARAM_NAMES):
        if name in mapping:
            vec[i] = _number(mapping[name], f"{where}.{name}")
        elif base is None:
            raise InputError(f"{where}: parameter {name!r} missing; give all of "
                             f"{', '.join(PARAM_NAMES)}")
    return vec


def _camera(sensor, params, where):
    model = _need(sensor, "model", where)
    try:
        width = int(_need(sensor, "width_px", where))
        height = int(_need(sensor, "height_px", where))
        pitch = _number(_need(sensor, "pixel_size_mm", where), f"{where}.pixel_size_mm")
        return Camera(model, width, height, pitch, params)
    except KeyError as exc:  # unknown model name from the camera registry
        raise InputError(f"{where}: {exc.args[0]}") from None


def _exterior(entry, where):
    if not all(k in entry for k in EXTERIOR_NAMES):
        return None
    values = [_number(entry[k], f"{where}.{k}") for k in EXTERIOR_NAMES]
    return np.r_[values[:3], gon_to_rad(values[3:])]


def _max_incidence(data):
    value = data.get("max_incidence_deg")
    return None if value is None else _number(value, "max_incidence_deg")


def _from_results(data, where):
    results = Results.from_json(data, where)
    try:
        common = results.camera_model()
        per_image = {image: results.camera_model(image) for image in results.interior_per_image}
    except KeyError as exc:  # unknown model name from the camera registry
        raise InputError(f"{where}: camera: {exc.args[0]}") from None
    exterior = {image: results.exterior(image) for image in results.images}
    return CameraSet(common, per_image, exterior, _max_incidence(data),
                     results.point_arrays()[1])


def _from_camera_file(data, where):
    common_params = _parameters(_need(data, "parameters", where), f"{where}: parameters")
    common = _camera(data, common_params, where)
    per_image, exterior = {}, {}
    for image, entry in (data.get("images") or {}).items():
        if "parameters" in entry:
            per_image[image] = _camera(data, _parameters(
                entry["parameters"], f"{where}: images.{image}.parameters", common_params), where)
        pose = _exterior(entry, f"{where}: images.{image}")
        if pose is not None:
            exterior[image] = pose
    return CameraSet(common, per_image, exterior, _max_incidence(data))


def load_cameras(path):
    """A CameraSet from results.json, truth/camera.json or our camera file (told apart by keys)."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    if "interior" in data:
        return _from_results(data, str(path))
    return _from_camera_file(data, str(path))


def load_camera(path, image=None):
    """The camera of `image` (or the common camera) from any of the files `load_cameras` reads."""
    return load_cameras(path).for_image(image)


def _sensor_dict(camera):
    return {"model": camera.model, "width_px": camera.width_px, "height_px": camera.height_px,
            "pixel_size_mm": camera.pixel_size_mm}


def camera_file_dict(cameras, source=""):
    """Our JSON camera file (module docstring) as a dict."""
    data = {"format": FORMAT, **_sensor_dict(cameras.common),
            "parameters": cameras.common.parameter_dict()}
    if cameras.max_incidence_deg is not None:
        data["max_incidence_deg"] = cameras.max_incidence_deg
    if source:
        data["source"] = source
    images = {}
    for image in sorted(set(cameras.per_image) | set(cameras.exterior)):
        entry = {}
        if image in cameras.exterior:
            pose = cameras.exterior[image]
            entry.update(zip(EXTERIOR_NAMES, [*map(float, pose[:3]),
                                              *map(float, rad_to_gon(pose[3:]))]))
        if image in cameras.per_image:
            entry["parameters"] = cameras.per_image[image].parameter_dict()
        images[image] = entry
    if images:
        data["images"] = images
    return data


def write_camera_file(path, cameras, source=""):
    write_json(Path(path), camera_file_dict(cameras, source))
