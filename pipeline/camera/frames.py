"""Frames and units (docs/conventions.md): pixel <-> image mm, gon <-> radians, omega-phi-kappa.

Radians inside the package, gon only at the edges (files, reports).
"""

import numpy as np

GON_PER_RAD = 200.0 / np.pi
# Exterior orientation as files and reports name it: metres, then gon (docs/conventions.md, Files).
EXTERIOR_NAMES = ("X0", "Y0", "Z0", "omega", "phi", "kappa")


def gon_to_rad(angle_gon):
    return np.asarray(angle_gon, dtype=float) / GON_PER_RAD


def rad_to_gon(angle_rad):
    return np.asarray(angle_rad, dtype=float) * GON_PER_RAD


def image_centre_px(width_px, height_px):
    """(2,) pixel coordinates of the image centre: pixel centres are integers from 0."""
    return np.array([(width_px - 1) / 2.0, (height_px - 1) / 2.0])


def pixel_to_image_mm(uv_px, width_px, height_px, pixel_size_mm):
    """(..., 2) pixel (u right, v down, origin at the top-left pixel centre) -> image mm (y up)."""
    uv = np.asarray(uv_px, dtype=float)
    cu, cv = image_centre_px(width_px, height_px)
    x = (uv[..., 0] - cu) * pixel_size_mm
    y = -(uv[..., 1] - cv) * pixel_size_mm
    return np.stack([x, y], axis=-1)


def image_mm_to_pixel(xy_mm, width_px, height_px, pixel_size_mm):
    """Inverse of :func:`pixel_to_image_mm`."""
    xy = np.asarray(xy_mm, dtype=float)
    cu, cv = image_centre_px(width_px, height_px)
    u = xy[..., 0] / pixel_size_mm + cu
    v = -xy[..., 1] / pixel_size_mm + cv
    return np.stack([u, v], axis=-1)


def _axis_rotations(angles_rad):
    """Elementary rotations R_omega (X), R_phi (Y), R_kappa (Z), each (..., 3, 3)."""
    a = np.asarray(angles_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(c[..., 0]), np.zeros_like(c[..., 0])
    co, cp, ck = c[..., 0], c[..., 1], c[..., 2]
    so, sp, sk = s[..., 0], s[..., 1], s[..., 2]
    r_omega = np.stack([one, zero, zero, zero, co, -so, zero, so, co], -1)
    r_phi = np.stack([cp, zero, sp, zero, one, zero, -sp, zero, cp], -1)
    r_kappa = np.stack([ck, -sk, zero, sk, ck, zero, zero, zero, one], -1)
    shape = a.shape[:-1] + (3, 3)
    return r_omega.reshape(shape), r_phi.reshape(shape), r_kappa.reshape(shape)


# Generators of the rotations about X, Y, Z: dR_axis/dangle = R_axis @ G_axis.
_GENERATORS = np.array(
    [
        [[0, 0, 0], [0, 0, -1], [0, 1, 0]],
        [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
        [[0, -1, 0], [1, 0, 0], [0, 0, 0]],
    ],
    dtype=float,
)


def rotation_matrix(angles_rad):
    """R = R_omega @ R_phi @ R_kappa from (..., 3) angles (omega, phi, kappa) in radians.

    Camera to object: X = X0 + R x.
    """
    r_o, r_p, r_k = _axis_rotations(angles_rad)
    return r_o @ r_p @ r_k


def rotation_matrix_derivatives(angles_rad):
    """dR/domega, dR/dphi, dR/dkappa stacked as (..., 3, 3, 3), the first 3 indexing the angle."""
    r_o, r_p, r_k = _axis_rotations(angles_rad)
    d_omega = r_o @ _GENERATORS[0] @ r_p @ r_k
    d_phi = r_o @ r_p @ _GENERATORS[1] @ r_k
    d_kappa = r_o @ r_p @ r_k @ _GENERATORS[2]
    return np.stack([d_omega, d_phi, d_kappa], axis=-3)


def angles_from_matrix(rotation):
    """(omega, phi, kappa) in radians from (..., 3, 3) R = R_omega R_phi R_kappa.

    At the gimbal lock (phi = +/-100 gon) only omega +/- kappa is defined; kappa is set to 0
    there so the result is finite and reproduces the matrix.
    """
    r = np.asarray(rotation, dtype=float)
    cos_phi = np.hypot(r[..., 0, 0], r[..., 0, 1])
    phi = np.arctan2(r[..., 0, 2], cos_phi)
    locked = cos_phi < 1e-12
    omega = np.where(locked, np.arctan2(r[..., 2, 1], r[..., 1, 1]),
                     np.arctan2(-r[..., 1, 2], r[..., 2, 2]))
    kappa = np.where(locked, 0.0, np.arctan2(-r[..., 0, 1], r[..., 0, 0]))
    return np.stack([omega, phi, kappa], axis=-1)
