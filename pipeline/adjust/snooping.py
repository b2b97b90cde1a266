"""Baarda's data snooping: remove gross errors by their normalised residuals and re-solve.

w = |v| / (sigma sqrt(qvv)) per image coordinate, with the a priori sigma of the observation
(Baarda's w-test), scaled down by the robust a posteriori s0 when the residuals are larger
than sigma (statistics.normalised_residuals); an image point is suspect when either
coordinate exceeds the critical value (3.29: alpha0 = 0.1 % two-sided per coordinate, so about
1 in 1,000 good coordinates is flagged in a large block).

Removing one gross error changes the residuals of its neighbours, so each round removes a
safe batch: the largest w, and further suspects only if their w is at least half the largest
and no larger suspect observes the same point (a gross error smears most into the other rays
of its point, less into its image; the smeared ones wait for the next round, when they are
back to normal).
"""

import numpy as np

from pipeline.adjust.prepare import min_points
from pipeline.adjust.problem import subset_layout
from pipeline.adjust.statistics import normalised_residuals


def select(layout, w, critical, fraction=0.5):
    """Mask (N,) of the observations to remove this round; w is (N,) the max over u, v."""
    suspects = np.flatnonzero(w > critical)
    chosen = np.zeros(len(w), bool)
    if not len(suspects):
        return chosen
    floor = fraction * w[suspects].max()
    points = set()
    for i in suspects[np.argsort(-w[suspects])]:
        p = int(layout.obs_point[i])
        chosen[i] = w[i] >= floor and p not in points
        points.add(p)  # a larger suspect blocks its point, chosen or not
    return chosen


def removable(layout, chosen, min_points, single_ray_ok):
    """Drop choices that would leave an image with fewer than min_points points or a point
    that needs two rays with one (those observations cannot be tested against the rest)."""
    keep = ~chosen
    per_image = np.bincount(layout.obs_image[keep], minlength=layout.n_images)
    rays = np.bincount(layout.obs_point[keep], minlength=layout.n_points)
    bad = (per_image[layout.obs_image] < min_points) | (
        (rays[layout.obs_point] < 2) & ~single_ray_ok[layout.obs_point])
    return chosen & ~bad


def rounds(layout, solved, settings, solve, outliers, warnings):
    """The rounds on a solution (state, lin, cov, iterations, damping): remove the suspects
    (select, removable), solve(layout, state, damping) again from the last state with the
    last damping (removing a few observations moves the solution little: one Gauss-Newton
    step, where a cold start crawled down from its damping again). Returns the layout and
    solution at the end; appends to outliers and warnings."""
    single_ray_ok = ~layout.point_free | layout.weighted
    state, lin, cov, iterations, damping = solved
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
        state, lin, cov, more, damping = solve(layout, state, damping)
        iterations += more
    else:
        if (normalised_residuals(lin, cov).max(1) > settings.critical_value).any():
            warnings.add(f"data snooping stopped after {settings.snooping_rounds} rounds "
                         "with suspect observations left; raise adjustment.snooping_rounds")
    return layout, (state, lin, cov, iterations, damping)
