"""Levenberg-Marquardt on the reduced normal equations (Gauss-Markov model, weighted).

A step is measured in units of the precision the observations give each unknown:
|dx_i| sqrt(N_ii) / s0, the change of the weighted fit it causes (N_ii = sum of the squared
whitened Jacobian column), with s0 = sqrt(vTPv / r) when the fit is worse than the a priori
sigma (a model that does not fit cannot be located more precisely than its residuals allow).
The iteration has converged when the largest such change is below `tolerance`, or when a
nearly undamped step lowers vTPv by less than the fraction min(tolerance^2 s0^2, 1e-5) of its
value. The fraction grows with s0 for models that fit badly: with large residuals
Gauss-Newton converges only linearly and would crawl on for many iterations that change
nothing reported (1e-5 of vTPv is 5e-6 of sigma0). A nearly Gauss-Newton step that the
linear model predicts to lower vTPv by less than that fraction is not taken at all: the
iteration ends before it instead of spending one more linearisation to confirm it.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.adjust.datum import null_space, to_start_values
from pipeline.adjust.normal import Normals, linearise
from pipeline.errors import ConvergenceError

MAX_DAMPING = 1e12
START_DAMPING = 1e-3  # a cold start (Marquardt's tau)
MAX_RELATIVE_DECREASE = 1e-5
# Damping below which a step is Gauss-Newton's for every direction the block determines (the
# equilibrated reduced systems of the bench blocks have eigenvalues >= 1e-4), so the decrease
# it predicts is the decrease still possible.
GAUSS_NEWTON = 1e-6


@dataclass(frozen=True)
class SolveInfo:
    iterations: int
    converged: bool
    reason: str
    cost: float
    damping: float  # the damping a next solve from this state can start with


def _s0(layout, cost):
    """sqrt(vTPv / r), but at least 1 (the a priori sigma)."""
    redundancy = max(layout.n_equations() - layout.n_unknowns() + layout.datum_defect, 1)
    return max(1.0, np.sqrt(cost / redundancy))


def _step_size(normals, layout, x_r, x_p, cost):
    s0 = _s0(layout, cost)
    d_r, d_p = normals.diagonal()
    d_r, d_p = d_r / s0**2, d_p / s0**2
    size = np.abs(x_r) * np.sqrt(d_r)
    free = layout.point_free
    point_size = np.abs(x_p[free]) * np.sqrt(d_p[free]) if free.any() else np.zeros(1)
    return float(max(size.max(initial=0.0), point_size.max(initial=0.0)))


def _predicted_decrease(normals, damping, x_r, x_p):
    """Decrease of vTPv the linear model predicts for the damped step: dx.g + lambda dx.D.dx."""
    d_r, d_p = normals.diagonal()
    gain = x_r @ normals.br + (x_p * normals.bp).sum()
    return float(gain + damping * (d_r @ x_r**2 + (d_p * x_p**2).sum()))


def _step(layout, state, normals, damping, free, factors):
    """(dx_r, dx_p) of the damped normal equations; None if singular. factors: [the last
    Cholesky factor of S or None], reused for a large S (factor.py) and replaced by each new
    one."""
    try:
        reduced = normals.reduce(damping)
        factor = reduced.factor(null_space(layout, state)[0] if free else None,
                                reuse=factors[0], overwrite=True)
        x_r, x_p = reduced.solve(factor)
    except np.linalg.LinAlgError:
        return None
    if factor.lower is not None:
        factors[0] = factor
    if not (np.isfinite(x_r).all() and np.isfinite(x_p).all()):
        return None
    return x_r, np.where(layout.point_free[:, None], x_p, 0.0)


def _trial(layout, state, x_r, x_p, free):
    """The state after the step and its linearisation."""
    trial = state.updated(layout, x_r, x_p)
    if free:
        trial = to_start_values(layout, trial)
    return trial, linearise(layout, trial)


def _negligible(cost, layout, tolerance):
    """A decrease of vTPv below this is no change of the fit: min(tolerance^2 s0^2, 1e-5)
    of vTPv (module docstring)."""
    return min(tolerance**2 * _s0(layout, cost) ** 2, MAX_RELATIVE_DECREASE) * cost


def levenberg_marquardt(layout, state, max_iterations=50, tolerance=1e-4,
                        damping=START_DAMPING, gauss_newton=GAUSS_NEWTON):
    """Iterate to convergence; returns (state, linearisation, normals, SolveInfo).

    The damping follows Nielsen (1999): after a step with gain ratio rho (actual over
    predicted decrease) it is scaled by max(1/10, 1 - (2 rho - 1)^3) (Nielsen: 1/3; 1/10
    reaches Gauss-Newton sooner on well-posed blocks), after a failure raised by a factor
    that doubles each time. `damping` is the start (SolveInfo.damping of a solve this one
    continues). A step that the linear model predicts to change the fit negligibly while the
    damping is at most `gauss_newton` is not taken: the state is converged as it is, without
    an iteration that only confirms it (a stage that only gives start values can take the
    flat test's bound, 1, instead of GAUSS_NEWTON). Raises ConvergenceError with its reason when the
    iteration limit is reached or no damping makes the cost decrease.
    """
    free = layout.datum_defect > 0
    if free:
        state = to_start_values(layout, state)
    lin = linearise(layout, state)
    if not lin.valid.all():
        bad = np.flatnonzero(~lin.valid)[0]
        raise ConvergenceError(
            f"image {layout.images[layout.obs_image[bad]]}: point "
            f"{layout.point_ids[layout.obs_point[bad]]} cannot be imaged from the start values")
    cost, size, factors = lin.cost, np.inf, [None]
    for iteration in range(1, max_iterations + 1):
        normals = Normals(layout, lin)
        if iteration == 1:
            normals.check_points_determined()
        raise_by, negligible = 2.0, _negligible(cost, layout, tolerance)
        while True:
            step = _step(layout, state, normals, damping, free, factors)
            if step is not None:
                x_r, x_p = step
                size = _step_size(normals, layout, x_r, x_p, cost)
                predicted = _predicted_decrease(normals, damping, x_r, x_p)
                if damping <= gauss_newton and abs(predicted) <= negligible:  # converged
                    return state, lin, normals, SolveInfo(iteration - 1, True, "cost", cost,
                                                          damping)
                trial, trial_lin = _trial(layout, state, x_r, x_p, free)
                if trial_lin.cost <= cost:
                    break
                if size < tolerance:  # no better point within rounding: done
                    return state, lin, normals, SolveInfo(iteration, True, "step", cost,
                                                          damping)
            damping *= raise_by
            raise_by *= 2.0
            if damping > MAX_DAMPING:
                raise ConvergenceError(
                    f"the adjustment stalled after {iteration} iterations (no damping lowers "
                    "the residuals); check the start values, the camera model or the "
                    "observations")
        decrease = cost - trial_lin.cost
        ratio = decrease / predicted if predicted > 0 else -1.0
        state, lin, cost = trial, trial_lin, trial_lin.cost
        # A small decrease means convergence only for a nearly Gauss-Newton step; a heavily
        # damped step is small because of the damping.
        flat = damping <= 1.0 and decrease <= _negligible(cost, layout, tolerance)
        damping = max(damping * max(0.1, 1.0 - (2.0 * ratio - 1.0) ** 3), 1e-12)
        if size < tolerance or flat:
            reason = "step" if size < tolerance else "cost"
            return state, lin, Normals(layout, lin), SolveInfo(iteration, True, reason, cost,
                                                               damping)
    raise ConvergenceError(
        f"no convergence within adjustment.max_iterations = {max_iterations} (last step "
        f"{size:.3g} x the precision); raise the limit or check start values and model")
