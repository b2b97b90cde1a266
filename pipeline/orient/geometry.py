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
    scale = np.array([1.0, -1.0]) / pitch  # mm -> px per image axis (_px)
    dq_dpcam *= scale[:, None]
    shape = dq_dpcam.shape[:-1]
    rot = np.broadcast_to(rotation, p_cam.shape[:-1] + (3, 3))
    d_point = np.empty(shape + (3,))
    d_exterior = np.empty(shape + (6,))
    q = [dq_dpcam[..., k] for k in range(3)]
    for j in range(3):  # d_point = dq_dpcam R^T, component by component
        d_point[..., j] = q[0] * rot[..., None, j, 0] + q[1] * rot[..., None, j, 1] \
            + q[2] * rot[..., None, j, 2]
    d_exterior[..., :3] = -d_point
    # x = (R exp[theta])^T d = x + [x]x theta to first order: d_theta = dq_dpcam [x]x, row by
    # row the cross product dq_row x p_cam.
    x, y, z = (p_cam[..., None, k] for k in range(3))
    d_exterior[..., 3] = q[1] * z - q[2] * y
    d_exterior[..., 4] = q[2] * x - q[0] * z
    d_exterior[..., 5] = q[0] * y - q[1] * x
    uv = image_mm_to_pixel(xy, width, height, pitch)
    dq_dparams *= scale[:, None]
    return uv, valid, dq_dparams, d_exterior, d_point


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
