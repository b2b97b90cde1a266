"""adjust(): spatial resection or self-calibrating bundle adjustment with data snooping."""

import numpy as np
from threadpoolctl import threadpool_limits

from pipeline.adjust.prepare import min_points, prepare
from pipeline.adjust.problem import subset_layout
from pipeline.adjust.results import AdjustmentResult
from pipeline.adjust.snooping import removable, select
from pipeline.adjust.solver import levenberg_marquardt
from pipeline.adjust.statistics import covariance, normalised_residuals


def _start(initial):
    """Start values as {"exteriors": {image: (6,)}, "params": {image: (10,)}}."""
    if initial is None or isinstance(initial, dict):
        return initial
    images = initial.images  # an AdjustmentResult
    return {"exteriors": {n: initial.exterior(n) for n in images},
            "params": {n: initial.camera_params(n) for n in images}}


def adjust(observations, reference, camera, settings, initial=None):
    """See _adjust; BLAS runs single-threaded: the dense systems here are small, and
    multi-threaded OpenBLAS on busy cores spins (one 370 x 370 Cholesky measured 1 s instead
    of 1 ms)."""
    with threadpool_limits(limits=1, user_api="blas"):
        return _adjust(observations, reference, camera, settings, initial)


def _adjust(observations, reference, camera, settings, initial=None):
    """Adjust io.Observations against an io.Reference with config.CameraConfig `camera` and
    config.AdjustmentConfig `settings`; `initial` optionally gives start values (a dict as in
    _start, or an earlier AdjustmentResult). Returns an AdjustmentResult.

    Raises InputError for unusable input and ConvergenceError when the iteration fails or the
    geometry cannot determine the unknowns.
    """
    layout, state, warnings = prepare(observations, reference, camera, settings,
                                      _start(initial))

    def solve(layout, state):
        state, lin, normals, info = levenberg_marquardt(
            layout, state, settings.max_iterations, settings.tolerance)
        return state, lin, covariance(layout, state, lin, normals), info.iterations

    state, lin, cov, iterations = solve(layout, state)
    outliers = []
    if settings.outlier_rejection:
        single_ray_ok = ~layout.point_free | layout.weighted
        for _ in range(settings.snooping_rounds):
            w = normalised_residuals(lin, cov).max(1)
            chosen = removable(layout, select(layout, w, settings.critical_value),
                               min_points(settings), single_ray_ok)
            if not chosen.any():
                break
            outliers += [{"image": layout.images[layout.obs_image[i]],
                          "id": layout.point_ids[layout.obs_point[i]],
                          "normalized_residual": float(w[i])} for i in np.flatnonzero(chosen)]
            layout = subset_layout(layout, ~chosen)
            state, lin, cov, more = solve(layout, state)
            iterations += more
        else:
            warnings.add(f"data snooping stopped after {settings.snooping_rounds} rounds with "
                         "suspect observations left; raise adjustment.snooping_rounds")
    return AdjustmentResult(layout, state, cov, lin, settings, camera, reference, iterations,
                            len(observations), outliers, list(warnings))
