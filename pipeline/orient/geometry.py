"""Geometry shared by the adjustment stages: local rotation updates, pixel Jacobians of the
collinearity equations, similarity transforms.

Rotations are carried as matrices and updated by a small local rotation vector theta,
R <- R @ exp([theta]x). Unlike increments of omega, phi, kappa this has no gimbal lock, so a
horizontal camera looking along X (phi = +/-100 gon) adjusts like any other; angles are
derived from R only for reporting.
"""

import numpy as np

from pipeline.camera import image_mm_to_pixel, project, project_with_jacobians


def skew(v):
    """[v]x as (..., 3, 3), so that skew(v) @ w = v x w."""
    v = np.asarray(v, dtype=float)
    z = np.zeros_like(v[..., 0])
    rows = [z, -v[..., 2], v[..., 1], v[..., 2], z, -v[..., 0], -v[..., 1], v[..., 0], z]
    return np.stack(rows, -1).reshape(v.shape[:-1] + (3, 3))


def rotation_from_vector(theta):
    """exp([theta]x) by Rodrigues' formula, (..., 3) -> (..., 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    angle = np.linalg.norm(theta, axis=-1)[..., None, None]
    k = skew(theta)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def _px(values_mm, pixel_size_mm, axis):
    """Scale axis `axis` (of length 2: x', y') to pixels: u = x'/p, v = -y'/p (plus offsets)."""
    shape = [1] * values_mm.ndim
    shape[axis] = 2
    return values_mm * (np.array([1.0, -1.0]) / pixel_size_mm).reshape(shape)


def camera_points(points_obj, rotation, centre):
    """x = R^T (X - X0) for matching leading axes."""
    d = np.asarray(points_obj, dtype=float) - centre
    return (d[..., None, :] @ rotation)[..., 0, :]


def project_px(model, sensor, points_obj, rotation, centre, params):
    """Pixel coordinates (..., 2) and the model's validity mask (no sensor check).

    sensor = (width_px, height_px, pixel_size_mm).
    """
    width, height, pitch = sensor
    xy, valid = project(model, camera_points(points_obj, rotation, centre), params)
    return image_mm_to_pixel(xy, width, height, pitch), valid


def linearise(model, sensor, points_obj, rotation, centre, params):
    """Pixel projections and their Jacobians for matching arrays of observations.

    Returns uv (N, 2), valid (N,), d_params (N, 2, 10), d_exterior (N, 2, 6) with respect
    to (X0, Y0, Z0, theta) (theta the local rotation of the module docstring) and
    d_point (N, 2, 3); all in pixels.
    """
    width, height, pitch = sensor
    p_cam = camera_points(points_obj, rotation, centre)
    xy, valid, dq_dparams, dq_dpcam = project_with_jacobians(model, p_cam, params)
    d_point = dq_dpcam @ np.swapaxes(rotation, -1, -2)
    # x = (R exp[theta])^T d = x + [x]x theta to first order.
    d_theta = dq_dpcam @ skew(p_cam)
    d_exterior = np.concatenate([-d_point, d_theta], axis=-1)
    uv = image_mm_to_pixel(xy, width, height, pitch)
    return (uv, valid, _px(dq_dparams, pitch, -2), _px(d_exterior, pitch, -2),
            _px(d_point, pitch, -2))


def similarity_transform(source, target, scale="lsq"):
    """s, R, t with target ~ s R source + t (Umeyama / Horn), for (N, 3) point sets.

    scale "lsq" is the least-squares scale; "rms" makes the RMS distance from the centroid
    equal in both sets (the free-network datum: centroid and scale of the start values).
    Returns None when the points do not fix a rotation (fewer than 3 or collinear).
    """
    src = np.asarray(source, dtype=float)
    dst = np.asarray(target, dtype=float)
    if len(src) < 3:
        return None
    cs, cd = src.mean(0), dst.mean(0)
    a, b = src - cs, dst - cd
    u, sv, vt = np.linalg.svd(b.T @ a)
    if sv[1] <= 1e-12 * max(sv[0], 1e-300):
        return None
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    fix = np.diag([1.0, 1.0, d])
    rot = u @ fix @ vt
    var_src = (a * a).sum()
    if scale == "rms":
        s = np.sqrt((b * b).sum() / var_src)
    else:
        s = (sv * np.diag(fix)).sum() / var_src
    return s, rot, cd - s * rot @ cs
