"""Start exteriors of many images at once: RANSAC per image, least squares for all images.

The refinement of robust_resection (Levenberg-Marquardt on the pixel residuals, camera fixed)
is a few dozen numpy calls on a few hundred points per image: for a block of 60 images the
per-call overhead was most of the start values' time. Here all images iterate together, each
with its own damping, cost and end (one linearisation of all their points per pass, the 6 x 6
normal equations per image summed by index and solved as one batch); the outcome per image is
that of robust_resection: the same two rounds of refinement and inlier re-selection.
"""

import numpy as np

from pipeline.camera import project
from pipeline.orient.damped import MAX_DAMPING
from pipeline.orient.geometry import camera_points, linearise, rotation_from_vector
from pipeline.orient.ransac_many import ransac_many
from pipeline.orient.resection import ResectionEstimate, _exterior, _failed


def _by_image(image, values, n):
    """(n, ...) sums of values (M, ...) by image (one bincount per entry: M is small)."""
    flat = values.reshape(len(values), -1)
    out = np.stack([np.bincount(image, c, minlength=n) for c in flat.T], 1)
    return out.reshape((n,) + values.shape[1:])


def _cost(res, valid, image, n, penalty):
    """Per image: squared residuals plus a fixed penalty per point the model cannot image."""
    return np.bincount(image, (res**2).sum(1) + penalty * ~valid, minlength=n)


def refine_many(uv, points, image, rotation, centre, camera, max_iterations=50, tol=1e-12):
    """Least-squares exteriors (rotation (n, 3, 3), centre (n, 3)) of n images from their
    points: uv (M, 2), points (M, 3), image (M,) in 0..n-1. Returns (rotation, centre,
    valid (M,), ok (n,)), ok False where fewer than 4 points are in front of the camera."""
    n = len(rotation)
    sensor = (camera.width_px, camera.height_px, camera.pixel_size_mm)
    penalty = float(camera.width_px**2 + camera.height_px**2)
    rot, cen = rotation.copy(), centre.copy()

    def evaluate(r, c):
        uv_hat, valid, _, jac, _ = linearise(camera.model, sensor, points, r[image], c[image],
                                             camera.params)
        res = np.where(valid[:, None], uv - uv_hat, 0.0)
        return res, valid, jac * valid[:, None, None], _cost(res, valid, image, n, penalty)

    res, valid, jac, cost = evaluate(rot, cen)
    counts = np.bincount(image, valid, minlength=n)
    ok = counts >= 4
    active, steps = ok.copy(), np.zeros(n, int)
    damping = np.full(n, 1e-3)
    normal = grad = diag = None
    fresh = np.ones(n, bool)  # the normal equations need forming at the current pose
    while active.any():
        if fresh.any():
            jac_t = np.swapaxes(jac, 1, 2)
            new_normal = _by_image(image, jac_t @ jac, n)
            new_grad = _by_image(image, (jac_t @ res[..., None])[..., 0], n)
            d = np.einsum("nii->ni", new_normal)
            new_diag = np.maximum(d, 1e-12 * d.max(1, keepdims=True))
            if normal is None:
                normal, grad, diag = new_normal, new_grad, new_diag
            else:
                normal[fresh], grad[fresh], diag[fresh] = (new_normal[fresh], new_grad[fresh],
                                                           new_diag[fresh])
        damped = normal + (damping[:, None] * diag)[:, :, None] * np.eye(6)
        step = np.zeros((n, 6))
        step[active] = _solve(damped[active], grad[active])
        trial_rot = rot @ rotation_from_vector(step[:, 3:])
        trial_cen = cen + step[:, :3]
        t_res, t_valid, t_jac, t_cost = evaluate(trial_rot, trial_cen)
        better = active & (t_cost <= cost)
        # worse: more damping, until MAX_DAMPING ends that image (at its last pose)
        worse = active & ~better
        damping[worse] *= 10.0
        active &= ~(worse & (damping > MAX_DAMPING))
        decrease = cost - t_cost
        take = better[image]
        rot[better], cen[better] = trial_rot[better], trial_cen[better]
        res[take], valid[take], jac[take] = t_res[take], t_valid[take], t_jac[take]
        cost = np.where(better, t_cost, cost)
        damping[better] = np.maximum(damping[better] * 0.1, 1e-9)
        steps += better
        size = np.sqrt((step**2 * diag).sum(1))
        done = better & ((decrease <= tol * np.maximum(cost, 1e-300)) | (size < 1e-10)
                         | (steps >= max_iterations))
        active &= ~done
        counts = np.bincount(image, valid, minlength=n)
        ok &= counts >= 4
        active &= ok
        fresh = better & active
    return rot, cen, valid, ok


def _solve(a, b):
    """Batched solve; a zero step where a system is singular (as robust_resection)."""
    try:
        return np.linalg.solve(a, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.zeros_like(b)
        for k in range(len(a)):
            try:
                out[k] = np.linalg.solve(a[k], b[k])
            except np.linalg.LinAlgError:
                pass
        return out


def _errors(camera, uv, points, image, rotation, centre):
    """Pixel reprojection errors (M,) of each point in its image; inf where not imaged."""
    xy, valid = project(camera.model, camera_points(points, rotation[image], centre[image]),
                        camera.params)
    return np.where(valid, np.linalg.norm(camera.mm_to_px(xy) - uv, axis=-1), np.inf)


SPREAD_GRID = 8  # cells per sensor side for the choice of well-spread points


def spread_subset(uv_px, image, n_images, size, max_points, rng):
    """Rows of at most `max_points` points per image, spread over the sensor: one random point
    from every occupied cell of an SPREAD_GRID x SPREAD_GRID grid, then a second from each,
    and so on (in random order within a round). All rows where an image has fewer."""
    cell = np.clip((uv_px / np.asarray(size, float) * SPREAD_GRID).astype(int), 0,
                   SPREAD_GRID - 1)
    key = (image * SPREAD_GRID + cell[:, 1]) * SPREAD_GRID + cell[:, 0]
    order = _shuffled_sort(key, rng)
    sorted_key = key[order]
    rank = np.empty(len(key), int)  # 0 for one point per cell, 1 for the next...
    rank[order] = np.arange(len(key)) - np.searchsorted(sorted_key, sorted_key)
    order = _shuffled_sort(image * (rank.max(initial=0) + 1) + rank, rng)
    start = np.searchsorted(image[order], np.arange(n_images))
    position = np.arange(len(order)) - start[image[order]]
    return np.sort(order[position < max_points])


def _shuffled_sort(key, rng):
    """Indices that sort the integer `key`, in random order among equal keys."""
    perm = rng.permutation(len(key))
    return perm[np.argsort(key[perm], kind="stable")]


def resect_many(uv_px, points_obj_m, bounds, camera, rng, threshold_px, max_points, refine_tol):
    """robust_resection of each image's points uv_px[bounds[a]:bounds[a + 1]] (with their
    object points), the least squares of all images at once. Each image is resected on at
    most `max_points` of its points, spread over the sensor (spread_subset; None: all): RANSAC,
    refinement and re-selection of inliers, as robust_resection does on all of them; its
    inliers are then all its points within threshold_px of that pose. Returns
    [ResectionEstimate]."""
    n = len(bounds) - 1
    image = np.repeat(np.arange(n), np.diff(bounds))
    rows = np.arange(len(uv_px)) if max_points is None else spread_subset(
        uv_px, image, n, (camera.width_px, camera.height_px), max_points, rng)
    sub = np.searchsorted(rows, bounds)
    found = _resect_subset(uv_px[rows], points_obj_m[rows], sub, camera, rng, threshold_px,
                           refine_tol)
    for a in range(n):  # a failure's mask over all of the image's points
        if not found[a].ok:
            found[a] = _failed(bounds[a + 1] - bounds[a], found[a].message)
    good = [a for a in range(n) if found[a].ok]
    if not good:
        return found
    sizes = np.array([bounds[a + 1] - bounds[a] for a in good])
    every = np.concatenate([np.arange(bounds[a], bounds[a + 1]) for a in good])
    rotation = np.array([found[a].rotation for a in good])
    centre = np.array([found[a].exterior[:3] for a in good])
    err = _errors(camera, uv_px[every], points_obj_m[every], np.repeat(np.arange(len(good)),
                                                                       sizes),
                  rotation, centre)
    finite = np.isfinite(uv_px[every]).all(1) & np.isfinite(points_obj_m[every]).all(1)
    inlier = finite & (err < threshold_px)  # err is inf where the model cannot image it
    ends = np.cumsum(sizes)
    for j, a in enumerate(good):
        mask, e = inlier[ends[j] - sizes[j]:ends[j]], err[ends[j] - sizes[j]:ends[j]]
        if mask.sum() < 4:  # the subset's pose fails the rest: keep the subset's verdict
            mask = np.zeros(sizes[j], bool)
            mask[rows[sub[a]:sub[a + 1]] - bounds[a]] = found[a].inliers
        found[a] = _estimate(rotation[j], centre[j], mask, e)
    return found


def _resect_subset(uv_px, points_obj_m, bounds, camera, rng, threshold_px, refine_tol):
    """resect_many on the given points themselves (all of them)."""
    n = len(bounds) - 1
    found = ransac_many(uv_px, points_obj_m, bounds, camera, rng, threshold_px,
                        camera.unproject_px(uv_px))
    out = [f if isinstance(f, ResectionEstimate) else None for f in found]
    todo = [a for a in range(n) if out[a] is None]
    rotation = np.array([found[a][0][0] for a in todo]).reshape(-1, 3, 3)
    centre = np.array([found[a][0][1] for a in todo]).reshape(-1, 3)
    inliers = {a: found[a][1] for a in todo}
    usable = {a: found[a][2] for a in todo}
    err = {}
    for _ in range(2):  # refine, then re-select inliers with the better pose
        rows = [bounds[a] + np.flatnonzero(inliers[a]) for a in todo]
        image = np.repeat(np.arange(len(todo)), [len(r) for r in rows])
        rows = np.concatenate(rows + [[]]).astype(int)
        rotation, centre, _, ok = refine_many(uv_px[rows], points_obj_m[rows], image,
                                              rotation, centre, camera, tol=refine_tol)
        again = []
        for k, a in enumerate(todo):
            s, e = bounds[a], bounds[a + 1]
            if not ok[k]:
                out[a] = _failed(e - s, "fewer than 4 points in front of the camera")
                continue
            every = np.arange(s, e)
            err[a] = _errors(camera, uv_px[every], points_obj_m[every],
                             np.zeros(len(every), int), rotation[k:k + 1], centre[k:k + 1])
            new = usable[a] & (err[a] < threshold_px)
            if new.sum() >= 4 and not np.array_equal(new, inliers[a]):
                inliers[a] = new
                again.append(k)
        keep = [k for k in again if out[todo[k]] is None]
        if not keep:
            break
        for k, a in enumerate(todo):  # the images that are finished keep their pose
            if k not in keep and out[a] is None:
                out[a] = _estimate(rotation[k], centre[k], inliers[a], err[a])
        todo = [todo[k] for k in keep]
        rotation, centre = rotation[keep], centre[keep]
    for k, a in enumerate(todo):
        if out[a] is None:
            out[a] = _estimate(rotation[k], centre[k], inliers[a], err[a])
    return out


def _estimate(rotation, centre, inliers, err):
    rms = float(np.sqrt(np.mean(err[inliers] ** 2)))
    return ResectionEstimate(_exterior(rotation, centre), inliers, rms, True, "")
