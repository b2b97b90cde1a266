"""Start values without user input.

Exterior orientation of one image from image points and their object coordinates: minimal
3-point solutions (Grunert's P3P) on unit rays of the camera frame, so rays beyond 90 degrees
and any attitude work, inside RANSAC with an MSAC score on pixel reprojection errors, then a
least-squares refinement with the camera fixed. Object points by forward intersection of rays.

Per-image failure is data: a ResectionEstimate with ok False and a message, never an exception.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import angles_from_matrix, project, rotation_matrix
from pipeline.orient.damped import damped_step
from pipeline.orient.geometry import linearise, rotation_from_vector

BATCH = 64
SCORED = 200


@dataclass(frozen=True)
class ResectionEstimate:
    """exterior (6,): X0, Y0, Z0 [m], omega, phi, kappa [rad]; inliers (N,) bool mask."""

    exterior: np.ndarray
    inliers: np.ndarray
    rms_px: float
    ok: bool
    message: str = ""

    @property
    def rotation(self):
        return rotation_matrix(self.exterior[3:])


def _failed(n, message):
    return ResectionEstimate(np.zeros(6), np.zeros(n, bool), float("inf"), False, message)


def _exterior(rotation, centre):
    return np.concatenate([centre, angles_from_matrix(rotation)])


def p3p(rays, points):
    """Grunert's solution (Haralick et al. 1994) for T minimal sets at once.

    rays (T, 3, 3) unit vectors in the camera frame, points (T, 3, 3) object coordinates.
    Returns rotations (T, 4, 3, 3), centres (T, 4, 3) with X = X0 + R x, and a mask (T, 4).
    """
    j1, j2, j3 = rays[:, 0], rays[:, 1], rays[:, 2]
    p1, p2, p3 = points[:, 0], points[:, 1], points[:, 2]
    a2 = ((p2 - p3) ** 2).sum(-1)
    b2 = ((p1 - p3) ** 2).sum(-1)
    c2 = ((p1 - p2) ** 2).sum(-1)
    ca, cb, cg = (j2 * j3).sum(-1), (j1 * j3).sum(-1), (j1 * j2).sum(-1)
    area = np.linalg.norm(np.cross(p2 - p1, p3 - p1), axis=-1)
    good = (b2 > 0) & (area > 1e-6 * np.maximum(a2, c2))
    b2 = np.where(good, b2, 1.0)
    q = (a2 - c2) / b2
    s = (a2 + c2) / b2
    coeffs = np.stack([
        (q - 1) ** 2 - 4 * c2 / b2 * ca**2,
        4 * (q * (1 - q) * cb - (1 - s) * ca * cg + 2 * c2 / b2 * ca**2 * cb),
        2 * (q**2 - 1 + 2 * q**2 * cb**2 + 2 * (b2 - c2) / b2 * ca**2
             - 4 * s * ca * cb * cg + 2 * (b2 - a2) / b2 * cg**2),
        4 * (-q * (1 + q) * cb + 2 * a2 / b2 * cg**2 * cb - (1 - s) * ca * cg),
        (1 + q) ** 2 - 4 * a2 / b2 * cg**2,
    ], -1)
    lead = coeffs[:, 0]
    good &= np.abs(lead) > 1e-12 * np.abs(coeffs).max(-1)
    monic = coeffs[:, 1:] / np.where(good, lead, 1.0)[:, None]
    companion = np.zeros((len(q), 4, 4))
    companion[:, 0, :] = -monic
    companion[:, 1, 0] = companion[:, 2, 1] = companion[:, 3, 2] = 1.0
    roots = np.linalg.eigvals(companion)
    v = roots.real
    valid = good[:, None] & (np.abs(roots.imag) < 1e-6 * (1 + np.abs(v)))
    den = 2 * (cg[:, None] - v * ca[:, None])
    u = ((q[:, None] - 1) * v**2 - 2 * q[:, None] * cb[:, None] * v + 1 + q[:, None])
    u = u / np.where(np.abs(den) > 1e-15, den, 1.0)
    s1sq = b2[:, None] / (1 + v**2 - 2 * v * cb[:, None])
    valid &= (np.abs(den) > 1e-15) & (s1sq > 0) & (u > 0) & (v > 0)
    s1 = np.sqrt(np.where(valid, s1sq, 1.0))
    cam = np.stack([s1[..., None] * j1[:, None], (u * s1)[..., None] * j2[:, None],
                    (v * s1)[..., None] * j3[:, None]], axis=-2)  # (T, 4, 3, 3)
    obj = np.broadcast_to(points[:, None], cam.shape)
    rot, centre = _absolute_orientation(cam, obj)
    return rot, centre, valid & np.isfinite(centre).all(-1)


def _absolute_orientation(cam, obj):
    """R, X0 with obj = X0 + R cam for point sets (..., n, 3) (Kabsch, no scale)."""
    cc, co = cam.mean(-2, keepdims=True), obj.mean(-2, keepdims=True)
    h = np.swapaxes(obj - co, -1, -2) @ (cam - cc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt))
    u = u * np.stack([np.ones_like(d), np.ones_like(d), np.where(d == 0, 1.0, d)], -1)[..., None, :]
    rot = u @ vt
    centre = co[..., 0, :] - (rot @ cc[..., 0, :, None])[..., 0]
    return rot, centre


def pose_errors(camera, uv, points, rotation, centre):
    """Pixel reprojection errors (..., K, N) of N points uv (..., N, 2), points (..., N, 3)
    under K poses (rotation (..., K, 3, 3), centre (..., K, 3)); inf where the model cannot
    image the point. The leading axes: images scored together (ransac_many.py)."""
    # x^T = (X - X0)^T R, (..., K, N, 3)
    p_cam = (points[..., None, :, :] - centre[..., :, None, :]) @ rotation
    xy, valid = project(camera.model, p_cam, camera.params)
    err = np.linalg.norm(camera.mm_to_px(xy) - uv[..., None, :, :], axis=-1)
    return np.where(valid, err, np.inf)


def trials_needed(inlier_ratio, confidence):
    """RANSAC's adaptive trial count: minimal sets of 3 needed to draw one of inliers only
    with `confidence`, at this inlier ratio (floored at 1e-3); 0 when every point is one."""
    ratio = np.maximum(inlier_ratio, 1e-3)
    miss = 1.0 - ratio**3
    with np.errstate(divide="ignore"):
        return np.where(miss <= 0, 0.0, np.log(1 - confidence) / np.log(np.maximum(miss, 1e-300)))


def _samples(rng, candidates, count):
    """`count` sets of 3 distinct entries of `candidates`."""
    keys = rng.random((count, len(candidates)))
    return candidates[np.argpartition(keys, 2, axis=1)[:, :3]]


def ransac(uv, points, camera, rng, threshold_px=10.0, max_trials=500, confidence=0.999,
           rays=None):
    """The RANSAC stage of robust_resection on float arrays uv (N, 2), points (N, 3):
    ((rotation, centre) of the best pose, inliers (N,), usable (N,)) or a failed
    ResectionEstimate. rays: (unit rays, valid) of uv if already computed."""
    n = len(uv)
    if len(points) != n:
        return _failed(n, f"{n} image points but {len(points)} object points")
    finite = np.isfinite(uv).all(1) & np.isfinite(points).all(1)
    rays, valid = camera.unproject_px(uv) if rays is None else rays
    usable = np.flatnonzero(finite & valid)
    if len(usable) < 4:
        return _failed(n, f"only {len(usable)} usable points; a resection needs at least 4")
    # Candidates are scored on at most SCORED points: enough to rank poses, and the cost of
    # scoring stays independent of the image's point count.
    score = usable if len(usable) <= SCORED else rng.choice(usable, SCORED, replace=False)
    best_cost, best, needed, trials = np.inf, None, max_trials, 0
    while trials < min(needed, max_trials):
        count = min(BATCH, max_trials - trials)
        trials += count
        pick = _samples(rng, usable, count)
        rot, centre, ok = p3p(rays[pick], points[pick])
        if not ok.any():
            continue
        rot, centre = rot[ok], centre[ok]
        err = pose_errors(camera, uv[score], points[score], rot, centre)
        cost = np.minimum(err**2, threshold_px**2).sum(1)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost, best = cost[k], (rot[k], centre[k])
            needed = float(trials_needed(float((err[k] < threshold_px).mean()), confidence))
    if best is None:
        return _failed(n, "no pose from minimal sets: the points are collinear or coincident")
    inliers = np.zeros(n, bool)
    inliers[usable] = pose_errors(camera, uv, points, best[0][None], best[1][None])[0, usable] \
        < threshold_px
    if inliers.sum() < 4:
        return _failed(n, f"only {int(inliers.sum())} points within {threshold_px} px of the "
                          "best pose; check the identities or raise threshold_px")
    return best, inliers, finite & valid


def robust_resection(uv_px, points_obj_m, camera, rng=None, threshold_px=10.0, max_trials=500,
                     confidence=0.999, max_refine=None, refine_tol=1e-12):
    """Exterior orientation of one image with `camera` (a pipeline.camera.Camera) fixed.

    uv_px (N, 2) measured points, points_obj_m (N, 3) their object coordinates. RANSAC over
    P3P minimal sets scored by MSAC with `threshold_px`, then least squares on the inliers.
    Returns a ResectionEstimate; ok is False (with the reason in message) if no pose explains
    at least 4 points. With `max_refine`, the least squares uses at most that many inliers,
    drawn at random (start values: the precision of all points is not needed), and stops
    at a relative decrease of the cost of `refine_tol`. (resect_many.py: many images.)
    """
    rng = np.random.default_rng() if rng is None else rng
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    points = np.asarray(points_obj_m, dtype=float).reshape(-1, 3)
    found = ransac(uv, points, camera, rng, threshold_px, max_trials, confidence)
    if isinstance(found, ResectionEstimate):
        return found
    best, inliers, usable = found
    n = len(uv)
    estimate = _exterior(*best)
    for _ in range(2):  # refine, then re-select inliers with the better pose
        fit = np.flatnonzero(inliers)
        if max_refine is not None and len(fit) > max_refine:
            fit = np.sort(rng.choice(fit, max_refine, replace=False))
        refined = refine_exterior(uv[fit], points[fit], camera, estimate, tol=refine_tol)
        if not refined.ok:
            return _failed(n, refined.message)
        estimate = refined.exterior
        err = pose_errors(camera, uv, points, refined.rotation[None], estimate[None, :3])[0]
        new = usable & (err < threshold_px)
        if new.sum() < 4 or np.array_equal(new, inliers):
            break
        inliers = new
    rms = float(np.sqrt(np.mean(err[inliers] ** 2)))
    return ResectionEstimate(estimate, inliers, rms, True, "")


def refine_exterior(uv_px, points_obj_m, camera, exterior, max_iterations=50, tol=1e-12):
    """Least-squares exterior orientation (camera fixed) from a start `exterior` (6,).

    Levenberg-Marquardt on the pixel residuals of all given points; points the model cannot
    image from the current pose count with a fixed penalty so costs stay comparable.
    """
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    points = np.asarray(points_obj_m, dtype=float).reshape(-1, 3)
    n = len(uv)
    sensor = (camera.width_px, camera.height_px, camera.pixel_size_mm)
    penalty = float(camera.width_px**2 + camera.height_px**2)
    rot = rotation_matrix(np.asarray(exterior, float)[3:])
    centre = np.asarray(exterior, float)[:3].copy()

    def evaluate(r, c):
        uv_hat, valid, _, jac, _ = linearise(camera.model, sensor, points, r, c, camera.params)
        res = np.where(valid[:, None], uv - uv_hat, 0.0)
        return res, valid, jac, (res**2).sum() + penalty * (~valid).sum()

    def trial(step):
        r_new, c_new = rot @ rotation_from_vector(step[3:]), centre + step[:3]
        res_new, valid_new, jac_new, cost_new = evaluate(r_new, c_new)
        return cost_new, (r_new, c_new, res_new, valid_new, jac_new)

    res, valid, jac, cost = evaluate(rot, centre)
    damping = 1e-3
    for _ in range(max_iterations):
        if valid.sum() < 4:
            return _failed(n, f"only {int(valid.sum())} points in front of the camera")
        j = jac[valid].reshape(-1, 6)
        normal, grad = j.T @ j, j.T @ res[valid].reshape(-1)
        diag = np.maximum(np.diag(normal), 1e-12 * np.diag(normal).max())
        step, cost_new, kept, damping = damped_step(normal, grad, np.diag(diag), damping, cost,
                                                    trial)
        if cost_new > cost:
            break
        decrease = cost - cost_new
        rot, centre, res, valid, jac = kept
        cost = cost_new
        damping = max(damping * 0.1, 1e-9)
        if decrease <= tol * max(cost, 1e-300) or np.sqrt(step @ (diag * step)) < 1e-10:
            break
    inliers = valid
    rms = float(np.sqrt((res[valid] ** 2).sum(1).mean())) if valid.any() else float("inf")
    return ResectionEstimate(_exterior(rot, centre), inliers, rms, bool(valid.sum() >= 4), "")


def forward_intersection(rays_obj, centres, point_index, n_points, min_angle_deg=1.0):
    """Least-squares intersection of rays (M, 3) from centres (M, 3) grouped by point_index.

    Returns points (n_points, 3) and ok (n_points,): False where fewer than two rays meet at
    an angle of at least min_angle_deg, or the point lies behind one of its rays.
    """
    d = np.asarray(rays_obj, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.asarray(centres, float)
    a = np.eye(3) - d[:, :, None] * d[:, None, :]
    normal = np.zeros((n_points, 3, 3))
    rhs = np.zeros((n_points, 3))
    np.add.at(normal, point_index, a)
    np.add.at(rhs, point_index, (a @ c[:, :, None])[:, :, 0])
    # The smallest eigenvalue of sum(I - d d^T) for two rays at angle g is 1 - cos(g).
    smallest = np.linalg.eigvalsh(normal)[:, 0]
    ok = smallest > 1.0 - np.cos(np.radians(min_angle_deg))
    safe = np.where(ok[:, None, None], normal, np.eye(3))
    points = np.linalg.solve(safe, rhs[:, :, None])[:, :, 0]
    depth = ((points[point_index] - c) * d).sum(-1)
    behind = np.zeros(n_points, bool)
    np.logical_or.at(behind, point_index, depth <= 0)
    return points, ok & ~behind
