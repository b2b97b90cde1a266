"""Additional parameters of paper Eqs. 15-16 (SPEC section 2) and their derivatives.

All functions take reduced image coordinates b = (xb, yb) in mm as (..., 2) and a parameter
array (..., 10) in the order of PARAM_NAMES; they broadcast over the leading axes.
"""

import numpy as np

PARAM_NAMES = ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2", "C1", "C2")
PARAM_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}
PARAM_UNITS = {
    "c": "mm", "x0": "mm", "y0": "mm", "A1": "mm^-2", "A2": "mm^-4", "A3": "mm^-6",
    "B1": "mm^-1", "B2": "mm^-1", "C1": "", "C2": "",
}
GROUPS = {
    "focal": ("c",),
    "principal_point": ("x0", "y0"),
    "radial": ("A1", "A2", "A3"),
    "decentering": ("B1", "B2"),
    "affinity": ("C1", "C2"),
}


def _unpack(b, params):
    p = np.asarray(params, dtype=float)
    xb, yb = b[..., 0], b[..., 1]
    return xb, yb, xb * xb + yb * yb, [p[..., i] for i in range(3, 10)]


def correction(b, params):
    """(dx, dy) as (..., 2)."""
    xb, yb, s, (a1, a2, a3, b1, b2, c1, c2) = _unpack(b, params)
    radial = a1 * s + a2 * s**2 + a3 * s**3
    dx = xb * radial + b1 * (s + 2 * xb * xb) + 2 * b2 * xb * yb + c1 * xb + c2 * yb
    dy = yb * radial + 2 * b1 * xb * yb + b2 * (s + 2 * yb * yb)
    return np.stack([dx, dy], axis=-1)


def dcorrection_db(b, params):
    """d(dx, dy)/d(xb, yb) as (..., 2, 2)."""
    xb, yb, s, (a1, a2, a3, b1, b2, c1, c2) = _unpack(b, params)
    radial = a1 * s + a2 * s**2 + a3 * s**3
    dradial_ds = a1 + 2 * a2 * s + 3 * a3 * s**2
    dxx = radial + 2 * xb * xb * dradial_ds + 6 * b1 * xb + 2 * b2 * yb + c1
    dxy = 2 * xb * yb * dradial_ds + 2 * b1 * yb + 2 * b2 * xb + c2
    dyx = 2 * xb * yb * dradial_ds + 2 * b1 * yb + 2 * b2 * xb
    dyy = radial + 2 * yb * yb * dradial_ds + 2 * b1 * xb + 6 * b2 * yb
    return np.stack([np.stack([dxx, dxy], -1), np.stack([dyx, dyy], -1)], -2)


def dcorrection_dap(b):
    """d(dx, dy)/d(A1, A2, A3, B1, B2, C1, C2) as (..., 2, 7); linear in the parameters."""
    xb, yb = b[..., 0], b[..., 1]
    s = xb * xb + yb * yb
    zero = np.zeros_like(xb)
    row_x = [xb * s, xb * s**2, xb * s**3, s + 2 * xb * xb, 2 * xb * yb, xb, yb]
    row_y = [yb * s, yb * s**2, yb * s**3, 2 * xb * yb, s + 2 * yb * yb, zero, zero]
    return np.stack([np.stack(row_x, -1), np.stack(row_y, -1)], -2)


def remove_correction(xy_reduced, params, max_iter=50, tol_mm=1e-10):
    """Solve b + correction(b) = xy_reduced for b by Newton's method.

    Returns (b, converged): converged is False where the step did not fall below tol_mm
    within max_iter iterations (the value there is the last iterate, not to be trusted).
    """
    target = np.asarray(xy_reduced, dtype=float)
    params = np.asarray(params, dtype=float)
    b = target - correction(target, params)
    converged = np.zeros(target.shape[:-1], dtype=bool)
    for _ in range(max_iter):
        residual = b + correction(b, params) - target
        jac = dcorrection_db(b, params) + np.eye(2)
        step = np.linalg.solve(jac, residual[..., None])[..., 0]
        step = np.where(np.isfinite(step), step, 0.0)
        b = b - step
        converged = np.linalg.norm(step, axis=-1) < tol_mm
        if converged.all():
            break
    final = np.linalg.norm(b + correction(b, params) - target, axis=-1)
    return b, converged & (final < tol_mm)
