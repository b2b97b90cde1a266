"""The RANSAC of many images at once: the first batch of minimal sets of every image drawn,
solved (P3P) and scored (MSAC) in one set of array operations.

resection.ransac, run image by image, is a few dozen numpy calls per batch on a hundred
points: for a block of many images mostly call overhead. A clean image needs one batch (the
adaptive trial count asks for 3 at 99 % inliers, 8 at 84 %); an image that needs more, or whose
batch gave no pose, runs resection.ransac itself, so the outcome per image is ransac's.
"""

import numpy as np

from pipeline.orient.resection import SCORED, p3p, pose_errors, ransac, trials_needed

CHUNK = 64  # images scored together: (CHUNK, 4 x trials, points) pose errors at a time
TRIALS = 8  # minimal sets per image in the batch: enough from 84 % inliers on


def _draw_three(rng, counts, trials):
    """(n, trials, 3) distinct indices below counts[a] for every image a (counts >= 3)."""
    u = rng.random((len(counts), trials, 3))
    n = counts[:, None]
    i = (u[..., 0] * n).astype(int)
    j = (u[..., 1] * (n - 1)).astype(int)
    j += j >= i
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    k = (u[..., 2] * (n - 2)).astype(int)
    k += k >= lo
    k += k >= hi
    return np.stack([i, j, k], -1)


def _padded(rows_per_image, width):
    """(n, width) rows, each image's first `width` of its rows, padded with its first row, and
    the (n, width) mask of the real ones."""
    out = np.zeros((len(rows_per_image), width), int)
    mask = np.zeros(out.shape, bool)
    for a, rows in enumerate(rows_per_image):
        out[a, :len(rows)], out[a, len(rows):], mask[a, :len(rows)] = rows, rows[0], True
    return out, mask


def ransac_many(uv, points, bounds, camera, rng, threshold_px, rays, trials=TRIALS,
                confidence=0.999):
    """resection.ransac of each image's points uv[bounds[a]:bounds[a + 1]] (rays: (unit rays,
    valid) of all uv): [((rotation, centre), inliers, usable) or a failed ResectionEstimate]."""
    n = len(bounds) - 1
    ray, valid = rays
    usable = np.isfinite(uv).all(1) & np.isfinite(points).all(1) & valid
    found = [None] * n
    todo = []
    for a in range(n):
        if usable[bounds[a]:bounds[a + 1]].sum() >= 4:
            todo.append(a)
        else:  # its failure, with ransac's message
            found[a] = ransac(uv[bounds[a]:bounds[a + 1]], points[bounds[a]:bounds[a + 1]],
                              camera, rng, threshold_px, rays=(ray[bounds[a]:bounds[a + 1]],
                                                               valid[bounds[a]:bounds[a + 1]]))
    for start in range(0, len(todo), CHUNK):
        _first_batch(uv, points, bounds, camera, rng, threshold_px, ray, usable,
                     todo[start:start + CHUNK], trials, confidence, found)
    return found


def _first_batch(uv, points, bounds, camera, rng, threshold_px, ray, usable, images, trials,
                 confidence, found):
    """One batch of `trials` minimal sets for each of `images`; fills found[a] where it
    settles the image (ransac's stopping rule), else runs ransac for it."""
    cand = [bounds[a] + np.flatnonzero(usable[bounds[a]:bounds[a + 1]]) for a in images]
    counts = np.array([len(c) for c in cand])
    width = counts.max()
    rows, _ = _padded(cand, width)
    pick = np.take_along_axis(rows, _draw_three(rng, counts, trials).reshape(len(images), -1),
                              1).reshape(-1, 3)
    rot, centre, ok = p3p(ray[pick], points[pick])  # (n trials, 4, ...)
    m = len(images)
    rot, centre, ok = (rot.reshape(m, -1, 3, 3), centre.reshape(m, -1, 3), ok.reshape(m, -1))
    scored = [c if len(c) <= SCORED else np.sort(rng.choice(c, SCORED, replace=False))
              for c in cand]
    srows, smask = _padded(scored, max(len(s) for s in scored))
    err = pose_errors(camera, uv[srows], points[srows], rot, centre)  # (m, K, S)
    cost = np.where(smask[:, None], np.minimum(err**2, threshold_px**2), 0.0).sum(-1)
    cost = np.where(ok, cost, np.inf)
    best = np.argmin(cost, 1)
    take = np.arange(m)
    hit = np.where(smask, err[take, best] < threshold_px, False).sum(1) / smask.sum(1)
    needed = trials_needed(hit, confidence)
    pose_rot, pose_centre = rot[take, best], centre[take, best]
    inlier = pose_errors(camera, uv[rows], points[rows], pose_rot[:, None],
                          pose_centre[:, None])[:, 0] < threshold_px  # (m, width)
    for j, a in enumerate(images):
        s, e = bounds[a], bounds[a + 1]
        inliers = np.zeros(e - s, bool)
        inliers[cand[j] - s] = inlier[j, :counts[j]]
        if np.isfinite(cost[j, best[j]]) and needed[j] <= trials and inliers.sum() >= 4:
            found[a] = (pose_rot[j], pose_centre[j]), inliers, usable[s:e]
        else:  # more trials needed: ransac's own loop
            found[a] = ransac(uv[s:e], points[s:e], camera, rng, threshold_px,
                              rays=(ray[s:e], usable[s:e]))
