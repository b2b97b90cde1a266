"""The size test against an image's own disc population: targets share one physical diameter
(targets.dot_diameter_m), so a disc image's size follows the image scale, which changes
smoothly from one target to the next. A disc much smaller than the discs around it is a
speck, wood grain or print, not a target.

The size is the major axis: foreshortening (tilt, the compression towards a fisheye's image
circle) shortens only the minor one. The margins on both sides, the renders' far small discs
and the real sheet's dots against its specks, are in bench/results.md (python -m bench
detect, real).
"""

import numpy as np

NEIGHBOURS = 8  # the discs whose median diameter predicts a disc's size
MIN_OTHERS = 3  # fewer discs in the image predict nothing


def predicted_diameter(uv, diameter, keep, k=NEIGHBOURS):
    """Median size of the (up to) k nearest other kept discs of each disc (NaN where the
    image holds fewer than MIN_OTHERS other kept discs). uv (N, 2) px, diameter (N,) px,
    any one measure of size (the detector passes the major axes)."""
    n_others = int(keep.sum()) - 1
    out = np.full(len(uv), np.nan)
    if n_others < MIN_OTHERS:
        return out
    k = min(k, n_others)
    from scipy.spatial import cKDTree  # here, as in target_planes: a costly import

    kept = np.flatnonzero(keep)
    near = kept[cKDTree(uv[kept]).query(uv, k + 1)[1]]          # (N, k + 1), self included
    # A kept disc finds itself among its k + 1 nearest: drop it; the others drop the last.
    own = near == np.arange(len(uv))[:, None]
    own[~own.any(1), -1] = True
    return np.median(diameter[near[~own].reshape(len(uv), k)], axis=1)


def too_small(uv, diameter, exempt, min_ratio):
    """Mask of discs smaller than `min_ratio` x their predicted diameter, and the prediction.

    Rounds until nothing changes: a cluster of specks predicts itself a small size, and
    only once its smallest members are out do its neighbours in the target field dominate.
    `exempt` discs (coded: their marker says they are targets) are never rejected but take
    part in every prediction. min_ratio 0 turns the test off."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    diameter = np.asarray(diameter, float)
    keep = np.ones(len(uv), bool)
    pred = np.full(len(uv), np.nan)
    if min_ratio <= 0:
        return ~keep, pred
    while True:
        pred = predicted_diameter(uv, diameter, keep)
        small = keep & ~exempt & (diameter < min_ratio * pred)
        if not small.any():
            return ~keep, pred
        keep &= ~small
