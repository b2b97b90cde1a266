"""Our adjustment (pipeline.adjust) on the same observations and known points as the peers.

A calibration with known target coordinates: bundle mode, datum `control` with every point
fixed (the peers' known board), the ten camera parameters estimated (or a given subset), the
configured defaults otherwise (outlier rejection on). Timed twice: from the engine's own start
values (inside the call, as OpenCV's calibrators compute theirs), and from the same start
exteriors as the scipy baseline (an adjustment against an adjustment).
"""

import dataclasses

import numpy as np

from bench.peers.accuracy import grid_limit_deg, predicted_grid_rms
from bench.peers.result import REPEATS, Fit, camera_projections, failed, rms_per_coordinate, timed
from bench.peers.scenario import NOMINAL_C_MM
from pipeline.adjust import adjust
from pipeline.camera import PARAM_NAMES, Camera, project_object
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.errors import PipelineError

METHOD = "ours"


def camera_config(truth, model=None):
    return CameraConfig(width_px=truth.width_px, height_px=truth.height_px,
                        pixel_size_mm=truth.pixel_size_mm, model=model or truth.model,
                        c_mm=NOMINAL_C_MM)


def settings(**changes):
    base = AdjustmentConfig()
    return dataclasses.replace(base, **dict(dict(mode="bundle", datum="control"), **changes))


def parameter_z_scores(result_json, truth_params):
    """(estimate - truth) / std of every estimated camera parameter (std > 0)."""
    common = result_json.get("interior", {}).get("common", {})
    z = [(entry["value"] - truth_params[PARAM_NAMES.index(name)]) / entry["std"]
         for name, entry in common.items() if name in PARAM_NAMES and entry.get("std", 0) > 0]
    return np.array(z)


def parameter_covariance(result):
    """(indices into PARAM_NAMES, (k, k) covariance s0^2 Q) of the common camera parameters,
    or None where the result does not expose its cofactors (results.json holds only the
    standard deviations and the strong correlations)."""
    try:
        layout, cov = result.layout, result.cov
        offset = 6 * layout.n_images
        block = cov.variance_factor * cov.m[offset:, offset:]
        labels = layout.cam_labels
    except AttributeError:
        return None
    if any(image is not None for _, image in labels):
        return None  # per-image parameters: no single lens to predict
    return np.array([PARAM_NAMES.index(name) for name, _ in labels]), block


def adjust_call(scenario, parameters=PARAM_NAMES, starts=None, **changes):
    """A zero-argument call of adjust() on the scenario (from `starts` (n_images, 6) if given;
    `changes` to the adjustment settings)."""
    camera = camera_config(scenario.truth)
    config = settings(parameters=tuple(parameters), sigma_px=scenario.noise_px, **changes)
    observations, reference = scenario.observations, scenario.reference
    initial = None if starts is None else {"exteriors": dict(zip(scenario.image_names, starts))}
    return lambda: adjust(observations, reference, camera, config, initial)


def fit(scenario, repeats=REPEATS, parameters=PARAM_NAMES, method=METHOD, starts=None):
    """Our calibration from its own start values (timed end to end, like the OpenCV calls);
    with `starts` (n_images, 6) also timed from those, the scipy baseline's start."""
    call = adjust_call(scenario, parameters)
    try:
        result, wall = timed(call, repeats)
        if starts is not None:
            _, wall_from_start = timed(adjust_call(scenario, parameters, starts), repeats)
    except PipelineError as err:
        return failed(method, f"{type(err).__name__}: {err}")
    names = scenario.image_names
    exteriors = np.array([result.exterior(name) for name in names])
    params = np.array([result.camera_params(name) for name in names])
    fitted = Camera(scenario.truth.model, scenario.truth.width_px, scenario.truth.height_px,
                    scenario.truth.pixel_size_mm, params[0])
    xy, _ = project_object(fitted.model, scenario.points[scenario.fit_point],
                           exteriors[scenario.fit_image], params[scenario.fit_image])
    rms = rms_per_coordinate(fitted.mm_to_px(xy) - scenario.fit_uv)
    summary = result.to_json()
    extra = {"sigma0_px": float(result.sigma0_px), "iterations": summary.get("iterations"),
             "outliers": len(summary.get("outliers", [])),
             "z": parameter_z_scores(summary, scenario.truth.params).tolist()}
    covariance = parameter_covariance(result)
    if covariance is not None:
        extra["predicted_grid_rms_px"], extra["predicted_grid_dof"] = predicted_grid_rms(
            fitted, *covariance, grid_limit_deg(scenario.spec.fov_deg))
    if starts is not None:
        extra["wall_from_start_s"] = wall_from_start
    if not result.converged:
        return failed(method, "did not converge", wall_s=wall, extra=extra)
    return Fit(method, True, "", wall, rms, len(scenario.fit_image), {}, extra,
               *camera_projections(scenario, fitted, exteriors))
