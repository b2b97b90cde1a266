"""Kalibr camchain YAML (github.com/ethz-asl/kalibr wiki "yaml formats") of a ds or eucm fit:
cam0 with camera_model, intrinsics ([xi alpha fu fv pu pv] or [alpha beta fu fv pu pv]),
distortion_model none, resolution [W, H], plus our fit_rms_px, fit_max_px, max_incidence_deg
and source (extra keys; Kalibr reads the ones it knows). Read back for `fisheye diff`."""

from pathlib import Path

import yaml

from pipeline.errors import InputError
from pipeline.io import atomic_write
from pipeline.use.unified import PARAM_NAMES, UnifiedCamera


def camchain_dict(fit, source=""):
    cam = {"camera_model": fit.model, "intrinsics": fit.intrinsics,
           "distortion_model": "none", "distortion_coeffs": [],
           "resolution": [int(fit.width_px), int(fit.height_px)],
           "rostopic": "/cam0/image_raw",
           "fit_rms_px": fit.fit_rms_px, "fit_max_px": fit.fit_max_px,
           "max_incidence_deg": fit.max_incidence_deg, "fov_deg": 2 * fit.max_incidence_deg,
           "n_rays": fit.n_rays}
    if source:
        cam["source"] = source
    return {"cam0": cam}


def write_camchain(path, fit, source=""):
    text = yaml.safe_dump(camchain_dict(fit, source), sort_keys=False, default_flow_style=None)
    atomic_write(Path(path), lambda handle: handle.write(text))


def _finite_list(value, n, where):
    ok = isinstance(value, list) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        raise InputError(f"{where}: expected a list of {n} numbers")
    return [float(v) for v in value]


def read_camchain(path, camera="cam0"):
    """The UnifiedCamera of one camera of a Kalibr camchain (ds or eucm)."""
    where = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise InputError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or not isinstance(data.get(camera), dict):
        raise InputError(f"{where}: no {camera!r}; expected a Kalibr camchain or an OpenCV "
                         "YAML export")
    cam = data[camera]
    model = cam.get("camera_model")
    if model not in PARAM_NAMES:
        raise InputError(f"{where}: {camera}.camera_model {model!r} is not supported; "
                         f"valid: {', '.join(PARAM_NAMES)}")
    values = _finite_list(cam.get("intrinsics"), 6, f"{where}: {camera}.intrinsics")
    width, height = _finite_list(cam.get("resolution"), 2, f"{where}: {camera}.resolution")
    field = cam.get("max_incidence_deg")
    return UnifiedCamera(model, int(width), int(height), tuple(values[:2]), tuple(values[2:]),
                         float(field) if isinstance(field, (int, float)) else None,
                         cam.get("fit_rms_px"), cam.get("fit_max_px"))
