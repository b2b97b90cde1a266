"""adjust(): spatial resection or self-calibrating bundle adjustment with data snooping."""

from dataclasses import replace

import numpy as np

from pipeline.adjust import flex as board_flex
from pipeline.adjust.normal import linearise
from pipeline.adjust.prepare import min_points, prepare
from pipeline.adjust.problem import point_subset, subset_layout, with_parameters
from pipeline.adjust.results import AdjustmentResult
from pipeline.adjust.rigid import attach
from pipeline.adjust.snooping import removable, select
from pipeline.adjust.solver import levenberg_marquardt
from pipeline.adjust.statistics import covariance, normalised_residuals
from pipeline.adjust.threads import blas_limit
from pipeline.errors import ConvergenceError

STAGE_ONE = ("c", "x0", "y0")


def _start(initial):
    """Start values as {"exteriors": {image: (6,)}, "params": {image: (10,)}}, and from an
    earlier AdjustmentResult also "points": {id: (3,)} (its adjusted points, a better start
    than points intersected with the nominal camera)."""
    if initial is None or isinstance(initial, dict):
        return initial
    images = initial.images  # an AdjustmentResult
    return {"exteriors": {n: initial.exterior(n) for n in images},
            "params": {n: initial.camera_params(n) for n in images},
            "points": dict(zip(initial.point_ids, initial.points_m))}


def _with_start_points(layout, state, start):
    """The state with the start's points where it has them (the other points as prepared)."""
    known = (start or {}).get("points")
    if not known:
        return state
    points = state.points.copy()
    for p, pid in enumerate(layout.point_ids):
        if pid in known:
            points[p] = known[pid]
    return replace(state, points=points)


STAGE_ONE_OBSERVATIONS = 5000  # a larger block's first stage runs on a sample of its points,
STAGE_ONE_PER_IMAGE = 20       # of at least this many observations and this many per image


def _stage_one_points(layout, rng):
    """Point indices for the first stage: all of a small block; of a large one every fixed or
    weighted point and a random sample of the free ones, about max(STAGE_ONE_OBSERVATIONS,
    STAGE_ONE_PER_IMAGE x images) observations (each image keeps ~N/n_images x the
    fraction: plenty for c, x0, y0 and the exteriors, which is all this stage gives the next;
    on the 60-image block 5,000 observations gave the same main iterations as 20,000)."""
    n_obs = len(layout.obs_image)
    target = max(STAGE_ONE_OBSERVATIONS, STAGE_ONE_PER_IMAGE * layout.n_images)
    if n_obs <= 2 * target:
        return None
    sampled = layout.point_free & ~layout.weighted
    pick = ~sampled | (rng.random(layout.n_points) < target / n_obs)
    return np.flatnonzero(pick)


def _first_stage(layout, state, settings):
    """Start values of the camera: from the nominal camera, first estimate only c, x0, y0 (one
    common set), then everything. Distortion and per-image parameters, freed at once far from
    the solution, make the iteration crawl along their correlations (c 20 % off, 4 images,
    per-image interior took 140 iterations instead of 20). Only start values are needed, so
    the first stage stops at 1 % of the precision and, on a large block, uses a sample of the
    points; if it fails it changes nothing."""
    first = tuple(n for n in STAGE_ONE if n in layout.estimated)
    if not first or (first == layout.estimated and layout.interior == "common"):
        return state, 0
    sample = _stage_one_points(layout, np.random.default_rng(0))
    stage, start = layout, state
    if sample is not None:
        stage = point_subset(layout, sample)
        start = replace(state, points=state.points[sample])
    try:
        solved, _, _, info = levenberg_marquardt(with_parameters(stage, first), start,
                                                 settings.max_iterations,
                                                 max(settings.tolerance, 1e-2))
    except ConvergenceError:
        return state, 0
    if sample is not None:
        points = state.points.copy()
        points[sample] = solved.points
        solved = replace(solved, points=points)
    return solved, info.iterations


def _flat_stage(layout, state, settings, iterations):
    """(state, iterations) with flat boards first (every camera parameter, no flex): bending
    the boards from the board start values, before the block has settled, can end in a false
    minimum (a sheet seen in 7 images bent by -8 mm instead of -0.7: sigma0 11 x the noise);
    from the flat solution it converges to the truth. Start values only, as _first_stage."""
    try:
        solved, _, _, info = levenberg_marquardt(
            with_parameters(layout, layout.estimated, layout.interior), state,
            settings.max_iterations, max(settings.tolerance, 1e-2))
    except ConvergenceError:
        return state, iterations
    return solved, iterations + info.iterations


GROSS_FLOOR_PX = 20.0  # never a gross error below this: unmodelled distortion at the start


def _screen_gross_errors(layout, state, settings):
    """(layout without gross errors, their outlier records) by the residuals at `state`.

    Gross: beyond 10 robust sigmas (1.4826 x median) of all residuals and GROSS_FLOOR_PX.
    Raises the ConvergenceError again when there is none, so a failure keeps its reason.
    """
    residual = np.hypot(*linearise(layout, state).residual_px.T)
    limit = max(10 * 1.4826 * float(np.median(residual)), GROSS_FLOOR_PX)
    single_ray_ok = ~layout.point_free | layout.weighted
    gross = removable(layout, residual > limit, min_points(settings), single_ray_ok)
    if not gross.any():
        raise ConvergenceError(f"no convergence within adjustment.max_iterations = "
                               f"{settings.max_iterations}, and no gross error above "
                               f"{limit:.0f} px to remove; check start values and model")
    records = [{"image": layout.images[layout.obs_image[i]],
                "id": layout.point_ids[layout.obs_point[i]],
                "normalized_residual": float(residual[i] / layout.sigma_px[i].max())}
               for i in np.flatnonzero(gross)]
    return subset_layout(layout, ~gross), records


def adjust(observations, reference, camera, settings, initial=None, boards=None, flex=None):
    """Adjust io.Observations against an io.Reference with config.CameraConfig `camera` and
    config.AdjustmentConfig `settings`; `initial` optionally gives start values (a dict as in
    _start, or an earlier AdjustmentResult); `boards` ({id: board name}) makes the points of
    those boards rigid bodies of unknown pose (pipeline/adjust/rigid.py; their start values in
    `reference` must be their layouts rigidly placed); `flex` (a table of ids, board, xyz_m
    such as pipeline.boards.table.BoardLayout) estimates the paraboloid flex of those boards
    among the rigid ones and the fixed datum board (pipeline/adjust/flex.py). Returns an
    AdjustmentResult.

    Raises InputError for unusable input and ConvergenceError when the iteration fails or the
    geometry cannot determine the unknowns.
    """
    # BLAS single-threaded: the dense systems here are small, and a multi-threaded OpenBLAS
    # on busy cores spins (one 370 x 370 Cholesky measured 1 s instead of 1 ms); only the
    # factorisation of a large reduced system takes 2 threads (factor.blas_threads).
    with blas_limit(1):
        return _adjust(observations, reference, camera, settings, initial, boards, flex)


def _adjust(observations, reference, camera, settings, initial, boards=None, flex=None):
    initial = _start(initial)
    layout, prepared, warnings = prepare(observations, reference, camera, settings, initial)
    start = _with_start_points(layout, prepared, initial)
    if boards:  # rigid boards: pose unknowns instead of point unknowns (rigid.py)
        layout, start = attach(layout, start, boards)
    if layout.point_board is not None:  # a rigid board's points: as the reference places
        on = layout.point_board[:, None] >= 0  # them (exactly its layout)
        start = replace(start, points=np.where(on, prepared.points, start.points))
    if flex is not None:  # board flex: k1, k2 unknowns per board (flex.py), from k = 0, so
        fixed = ~layout.point_free[:, None]  # every fixed point as the reference places it
        start = replace(start, points=np.where(fixed, prepared.points, start.points))
        layout, start = board_flex.attach(layout, start, flex)

    def solve(layout, state):
        state, lin, normals, info = levenberg_marquardt(
            layout, state, settings.max_iterations, settings.tolerance)
        return state, lin, covariance(layout, state, lin, normals), info.iterations

    def staged(layout):
        state, first = _first_stage(layout, start, settings) if initial is None else (start, 0)
        if initial is None and layout.flex is not None:
            state, first = _flat_stage(layout, state, settings, first)
        state, lin, cov, iterations = solve(layout, state)
        return state, lin, cov, iterations + first

    outliers = []
    try:
        state, lin, cov, iterations = staged(layout)
    except ConvergenceError:
        if not settings.outlier_rejection:
            raise
        # A blunder of hundreds of pixels can keep LM from converging at all (and drags the
        # first stage with it) before data snooping gets a say: screen the residuals at the
        # start values (per-image resections) robustly, and solve again without them.
        layout, removed = _screen_gross_errors(layout, start, settings)
        outliers += removed
        state, lin, cov, iterations = staged(layout)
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
            if (normalised_residuals(lin, cov).max(1) > settings.critical_value).any():
                warnings.add(f"data snooping stopped after {settings.snooping_rounds} rounds "
                             "with suspect observations left; raise "
                             "adjustment.snooping_rounds")
    return AdjustmentResult(layout, state, cov, lin, settings, camera, reference, iterations,
                            len(observations), outliers, list(warnings))
