"""What a user would write by hand: our lens model (pipeline.camera) fitted with
scipy.optimize.least_squares and its default finite-difference Jacobian.

Unknowns: the ten camera parameters and the six exterior parameters (omega, phi, kappa) of
every image; the 3D points are the same known control coordinates the other methods get.
Start: nominal c, zero for the rest, exteriors from a robust resection with the nominal
camera (pipeline.orient.resection), done before the timed call.
"""

import numpy as np
from scipy.optimize import least_squares

from bench.peers.result import REPEATS, Fit, camera_projections, failed, rms_per_coordinate, timed
from bench.peers.scenario import NOMINAL_C_MM
from pipeline.camera import Camera, parameter_vector, project_object
from pipeline.orient.resection import robust_resection

METHOD = "scipy least_squares"


def nominal_camera(scenario):
    t = scenario.truth
    return Camera(t.model, t.width_px, t.height_px, t.pixel_size_mm,
                  parameter_vector(c=NOMINAL_C_MM))


def start_exteriors(scenario, seed=0):
    """(n_images, 6) exteriors by resection with the nominal camera, and failure messages."""
    camera = nominal_camera(scenario)
    rng = np.random.default_rng(seed)
    starts, errors = [], []
    for i, name in enumerate(scenario.image_names):
        sel = scenario.fit_image == i
        est = robust_resection(scenario.fit_uv[sel], scenario.points[scenario.fit_point[sel]],
                               camera, rng=rng, threshold_px=30.0)
        starts.append(est.exterior)
        if not est.ok:
            errors.append(f"{name}: {est.message}")
    return np.array(starts), errors


def residual_function(scenario):
    """r(x) in px for x = (10 camera parameters, 6 per image) over the fit observations."""
    camera = nominal_camera(scenario)
    points = scenario.points[scenario.fit_point]
    n_images = len(scenario.image_names)

    def residuals(x):
        exteriors = x[10:].reshape(n_images, 6)
        xy, _ = project_object(camera.model, points, exteriors[scenario.fit_image], x[:10])
        return (camera.mm_to_px(xy) - scenario.fit_uv).ravel()
    return residuals


def solve_call(scenario, starts):
    """A zero-argument least_squares call from nominal c and the start exteriors (n, 6)."""
    x0 = np.concatenate([parameter_vector(c=NOMINAL_C_MM), np.ravel(starts)])
    residuals = residual_function(scenario)
    # Defaults throughout (trf, 2-point differences): x_scale="jac" or method="lm" change
    # neither the minimum nor the time by more than ~20 % here.
    return lambda: least_squares(residuals, x0)


def fit(scenario, repeats=REPEATS, starts=None):
    if starts is None:
        starts, errors = start_exteriors(scenario)
        if errors:
            return failed(METHOD, "resection failed: " + "; ".join(errors))
    solution, wall = timed(solve_call(scenario, starts), repeats)
    if not solution.success:
        return failed(METHOD, f"least_squares: {solution.message}", wall_s=wall)
    params = solution.x[:10]
    exteriors = solution.x[10:].reshape(-1, 6)
    camera = Camera(scenario.truth.model, scenario.truth.width_px, scenario.truth.height_px,
                    scenario.truth.pixel_size_mm, params)
    return Fit(METHOD, True, "", wall, rms_per_coordinate(solution.fun),
               len(scenario.fit_image), {}, {"nfev": solution.nfev, "params": params.tolist()},
               *camera_projections(scenario, camera, exteriors))

