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
