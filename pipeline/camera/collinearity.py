"""Object space -> image: x = R^T (X - X0) (paper Eq. 6), then the camera model.

Exterior orientation is (X0, Y0, Z0, omega, phi, kappa), metres and radians, as (..., 6).
"""

import numpy as np

from pipeline.camera.frames import rotation_matrix, rotation_matrix_derivatives
from pipeline.camera.model import project, project_with_jacobians


def object_to_camera(points_obj, exterior):
    """Camera-frame coordinates (..., 3) of object points (..., 3)."""
    e = np.asarray(exterior, dtype=float)
    d = np.asarray(points_obj, dtype=float) - e[..., :3]
    r = rotation_matrix(e[..., 3:6])
    return np.einsum("...ji,...j->...i", r, d)


def project_object(model, points_obj, exterior, params):
    """Image mm (..., 2) and validity mask of object points seen from `exterior`."""
    return project(model, object_to_camera(points_obj, exterior), params)


def project_object_with_jacobians(model, points_obj, exterior, params):
    """Image mm, mask, dq_dparams (..., 2, 10), dq_dexterior (..., 2, 6), dq_dpoint (..., 2, 3)."""
    e = np.asarray(exterior, dtype=float)
    d = np.asarray(points_obj, dtype=float) - e[..., :3]
    r = rotation_matrix(e[..., 3:6])
    dr = rotation_matrix_derivatives(e[..., 3:6])  # (..., 3 angles, 3, 3)
    p_cam = np.einsum("...ji,...j->...i", r, d)
    xy, valid, dq_dparams, dq_dpcam = project_with_jacobians(model, p_cam, params)
    r_t = np.swapaxes(r, -1, -2)
    dq_dpoint = dq_dpcam @ r_t
    dpcam_dangles = np.einsum("...kji,...j->...ik", dr, d)  # (..., 3, 3 angles)
    dq_dexterior = np.concatenate([-dq_dpoint, dq_dpcam @ dpcam_dangles], axis=-1)
    return xy, valid, dq_dparams, dq_dexterior, dq_dpoint
