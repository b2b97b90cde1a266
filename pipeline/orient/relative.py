"""Relative orientation of two images from unit rays (bearing vectors), valid past 90 degrees.

Frames as in docs/conventions.md: X = X0 + R x. With image 1 at the origin (R1 = I, X0 = 0)
and image 2 at (R, t), a point seen along d1 and d2 satisfies s1 d1 = t + s2 R d2, so d1, t and
R d2 are coplanar: d1^T E d2 = 0 with E = [t]x R. Working on rays rather than on normalised
image coordinates (x/z, y/z) keeps rays beyond 90 degrees (z > 0 backwards) meaningful: the
coplanarity holds for any direction, and the cheirality test asks for positive distances s1,
s2 along the rays instead of positive z.

E comes from the linear 8-point algorithm on rays inside RANSAC, scored by MSAC on the angular
distance of each ray from its epipolar plane, re-estimated on all inliers and refined by
least squares on the angular errors (rotation vector + baseline direction).
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pipeline.orient.geometry import rotation_from_vector, skew

BATCH = 128


@dataclass(frozen=True)
class RelativeOrientation:
    """rotation (3, 3) and unit baseline (3,) of image 2 in the frame of image 1; inliers (N,)."""

    rotation: np.ndarray
    baseline: np.ndarray
    inliers: np.ndarray
    rms_rad: float
    ok: bool
    message: str = ""


def _failed(n, message):
    return RelativeOrientation(np.eye(3), np.zeros(3), np.zeros(n, bool), np.inf, False, message)


def essential_linear(d1, d2):
    """E (..., 3, 3) from >= 8 ray pairs (..., M, 3) by least squares, projected onto the
    essential manifold (singular values 1, 1, 0)."""
    a = (d1[..., :, :, None] * d2[..., :, None, :]).reshape(d1.shape[:-1] + (9,))
    _, _, vt = np.linalg.svd(a)
    e = vt[..., -1, :].reshape(d1.shape[:-2] + (3, 3))
    u, _, vt = np.linalg.svd(e)
    return u @ (np.array([1.0, 1.0, 0.0])[:, None] * vt)


def angular_errors(e, d1, d2):
    """Angles (..., N) of the rays from their epipolar planes, the larger of the two images.

    e (..., 3, 3); d1, d2 (N, 3) unit rays."""
    n1 = np.einsum("...ij,nj->...ni", e, d2)            # plane normal in image 1
    n2 = np.einsum("...ji,nj->...ni", e, d1)            # plane normal in image 2
    s1 = np.abs((n1 * d1).sum(-1)) / np.maximum(np.linalg.norm(n1, axis=-1), 1e-300)
    s2 = np.abs((n2 * d2).sum(-1)) / np.maximum(np.linalg.norm(n2, axis=-1), 1e-300)
    return np.arcsin(np.clip(np.maximum(s1, s2), 0.0, 1.0))


def ray_distances(rotation, baseline, d1, d2):
    """Distances s1, s2 (N,) along the rays of the closest points: s1 d1 ~ t + s2 R d2."""
    r2 = d2 @ rotation.T
    b = (d1 * r2).sum(-1)
    det = 1.0 - b**2
    safe = np.where(det > 1e-12, det, 1.0)
    td1, tr2 = d1 @ baseline, r2 @ baseline
    s1 = (td1 - b * tr2) / safe
    s2 = (b * td1 - tr2) / safe
    return np.where(det > 1e-12, s1, 0.0), np.where(det > 1e-12, s2, 0.0)


def decompose(e, d1, d2):
    """(R, t) of the four factorisations of E that puts most points in front of both rays."""
    u, _, vt = np.linalg.svd(e)
    u = u * np.sign(np.linalg.det(u))
    vt = vt * np.sign(np.linalg.det(vt))
    w = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    best, best_count = None, -1
    for rot in (u @ w @ vt, u @ w.T @ vt):
        for t in (u[:, 2], -u[:, 2]):
            s1, s2 = ray_distances(rot, t, d1, d2)
            count = int(((s1 > 0) & (s2 > 0)).sum())
            if count > best_count:
                best, best_count = (rot, t), count
    return best


def _refine(rotation, baseline, d1, d2):
    """Least squares on the epipolar-plane distances over (local rotation, baseline on the
    unit sphere via two tangent steps)."""
    a = np.linalg.svd(baseline[None])[2][1:]  # two unit vectors orthogonal to the baseline

    def pose(x):
        t = baseline + a.T @ x[3:]
        return rotation @ rotation_from_vector(x[:3]), t / np.linalg.norm(t)

    def residual(x):
        rot, t = pose(x)
        n1 = (skew(t) @ rot @ d2.T).T
        return (n1 * d1).sum(-1) / np.maximum(np.linalg.norm(n1, axis=-1), 1e-300)

    fit = least_squares(residual, np.zeros(5), method="lm", xtol=1e-12, ftol=1e-12)
    return pose(fit.x)


def relative_orientation(d1, d2, threshold_rad, rng=None, max_trials=2000, confidence=0.999):
    """RelativeOrientation of image 2 relative to image 1 from corresponding unit rays (N, 3).

    RANSAC over 8-ray samples (MSAC with threshold_rad), the linear estimate on the inliers,
    then least-squares refinement; ok is False with a reason when fewer than 12 pairs fit or
    the rays show no baseline (all points at infinity for this pair).
    """
    rng = np.random.default_rng() if rng is None else rng
    d1, d2 = np.asarray(d1, float), np.asarray(d2, float)
    n = len(d1)
    if n < 12:
        return _failed(n, f"{n} common rays; a relative orientation needs at least 12")
    best_cost, best_e, needed, trials = np.inf, None, max_trials, 0
    while trials < min(needed, max_trials):
        count = min(BATCH, max_trials - trials)
        trials += count
        keys = rng.random((count, n))
        pick = np.argpartition(keys, 7, axis=1)[:, :8]
        e = essential_linear(d1[pick], d2[pick])
        err = angular_errors(e, d1, d2)
        cost = (np.minimum(err, threshold_rad) ** 2).sum(1)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost, best_e = cost[k], e[k]
            ratio = max(float((err[k] < threshold_rad).mean()), 1e-3)
            miss = 1.0 - ratio**8
            needed = trials if miss <= 0 else np.log(1 - confidence) / np.log(miss)
    inliers = angular_errors(best_e, d1, d2) < threshold_rad
    for _ in range(3):
        if inliers.sum() < 12:
            return _failed(n, f"only {int(inliers.sum())} rays fit one relative orientation")
        e = essential_linear(d1[inliers], d2[inliers])
        inliers = angular_errors(e, d1, d2) < threshold_rad
    rot, t = decompose(e, d1[inliers], d2[inliers])
    rot, t = _refine(rot, t, d1[inliers], d2[inliers])
    e = skew(t) @ rot
    err = angular_errors(e, d1, d2)
    s1, s2 = ray_distances(rot, t, d1, d2)
    inliers = (err < threshold_rad) & (s1 > 0) & (s2 > 0)
    if inliers.sum() < 12:
        return _failed(n, f"only {int(inliers.sum())} rays in front of both images")
    rms = float(np.sqrt(np.mean(err[inliers] ** 2)))
    return RelativeOrientation(rot, t, inliers, rms, True)


def triangulation_angles(rotation, baseline, d1, d2):
    """Angles (N,) between the two rays of each point in object space (parallax)."""
    s1, _ = ray_distances(rotation, baseline, d1, d2)
    a = s1[:, None] * d1
    b = a - baseline
    cos = (a * b).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1),
                                       1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))
