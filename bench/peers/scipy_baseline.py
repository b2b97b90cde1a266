"""What a user would write by hand: our lens model (pipeline.camera) fitted with
scipy.optimize.least_squares in its best configuration for this problem: the Jacobian's
sparsity pattern given (`jac_sparsity`: finite differences by groups of columns that share
no residual, and the sparse lsmr trust-region solver) and `x_scale="jac"` (unknowns of very
different units scaled by their Jacobian columns). Against its defaults (a dense 2-point
Jacobian) this halves the time at the same minimum.

Unknowns: the ten camera parameters and the six exterior parameters (omega, phi, kappa) of
every image; the 3D points are the same known control coordinates the other methods get.
Start: nominal c, zero for the rest, exteriors from a robust resection with the nominal
camera (pipeline.orient.resection), done before the timed call.
"""

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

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


def jacobian_sparsity(scenario):
    """(2N, 10 + 6 n_images) 0/1 pattern: each coordinate depends on the ten camera
    parameters and the six exterior parameters of its image."""
    image = np.repeat(np.asarray(scenario.fit_image), 2)
    cols = np.concatenate([np.broadcast_to(np.arange(10), (len(image), 10)),
                           10 + 6 * image[:, None] + np.arange(6)], axis=1)
    rows = np.broadcast_to(np.arange(len(image))[:, None], cols.shape)
    shape = (len(image), 10 + 6 * len(scenario.image_names))
    return csr_matrix((np.ones(cols.size), (rows.ravel(), cols.ravel())), shape=shape)


def solve_call(scenario, starts, best=True):
    """A zero-argument least_squares call from nominal c and the start exteriors (n, 6):
    the best configuration (module docstring), or scipy's defaults with best=False."""
    x0 = np.concatenate([parameter_vector(c=NOMINAL_C_MM), np.ravel(starts)])
    residuals = residual_function(scenario)
    if not best:
        return lambda: least_squares(residuals, x0)
    sparsity = jacobian_sparsity(scenario)
    return lambda: least_squares(residuals, x0, jac_sparsity=sparsity, x_scale="jac")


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

