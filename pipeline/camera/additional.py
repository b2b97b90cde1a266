"""Additional parameters of paper Eqs. 15-16 (docs/conventions.md) and their derivatives.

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


def correction_terms(xb, yb, params, derivatives=True):
    """dx, dy and, with `derivatives`, (ddx/dxb, ddx/dyb, ddy/dxb, ddy/dyb) for reduced
    coordinates xb, yb (...) as separate arrays: the one formula behind correction and
    dcorrection_db, and the Jacobian of the projection (component arrays, no (..., 2, 2)
    temporaries)."""
    p = np.asarray(params, dtype=float)
    a1, a2, a3, b1, b2, c1, c2 = (p[..., i] for i in range(3, 10))
    s = xb * xb + yb * yb
    radial = s * (a1 + s * (a2 + s * a3))
    xy2 = 2 * xb * yb
    dx = xb * radial + b1 * (s + 2 * xb * xb) + b2 * xy2 + c1 * xb + c2 * yb
    dy = yb * radial + b1 * xy2 + b2 * (s + 2 * yb * yb)
    if not derivatives:
        return dx, dy, None
    dradial_ds = a1 + s * (2 * a2 + 3 * a3 * s)
    cross = xy2 * dradial_ds + 2 * b1 * yb + 2 * b2 * xb
    dxx = radial + 2 * xb * xb * dradial_ds + 6 * b1 * xb + 2 * b2 * yb + c1
    dyy = radial + 2 * yb * yb * dradial_ds + 2 * b1 * xb + 6 * b2 * yb
    return dx, dy, (dxx, cross + c2, cross, dyy)


def correction(b, params):
    """(dx, dy) as (..., 2)."""
    dx, dy, _ = correction_terms(b[..., 0], b[..., 1], params, derivatives=False)
    return np.stack([dx, dy], axis=-1)


def dcorrection_db(b, params):
    """d(dx, dy)/d(xb, yb) as (..., 2, 2)."""
    _, _, (dxx, dxy, dyx, dyy) = correction_terms(b[..., 0], b[..., 1], params)
    return np.stack([dxx, dxy, dyx, dyy], -1).reshape(dxx.shape + (2, 2))


def dcorrection_dap_into(out, xb, yb):
    """Write d(dx, dy)/d(A1, A2, A3, B1, B2, C1, C2) into out (..., 2, 7)."""
    s = xb * xb + yb * yb
    s2 = s * s
    xy2 = 2 * xb * yb
    out[..., 0, :] = np.stack([xb * s, xb * s2, xb * s2 * s, s + 2 * xb * xb, xy2, xb, yb], -1)
    out[..., 1, :5] = np.stack([yb * s, yb * s2, yb * s2 * s, xy2, s + 2 * yb * yb], -1)
    out[..., 1, 5:] = 0.0
    return out


def dcorrection_dap(b):
    """d(dx, dy)/d(A1, A2, A3, B1, B2, C1, C2) as (..., 2, 7); linear in the parameters."""
    return dcorrection_dap_into(np.empty(b.shape[:-1] + (2, 7)), b[..., 0], b[..., 1])


def _solve_2x2(jac, rhs):
    """Batched closed-form solve of (..., 2, 2) systems; zero where singular."""
    a, b = jac[..., 0, 0], jac[..., 0, 1]
    c, d = jac[..., 1, 0], jac[..., 1, 1]
    det = a * d - b * c
    ok = np.abs(det) > 1e-300
    safe = np.where(ok, det, 1.0)
    x = (d * rhs[..., 0] - b * rhs[..., 1]) / safe
    y = (a * rhs[..., 1] - c * rhs[..., 0]) / safe
    return np.where(ok[..., None], np.stack([x, y], axis=-1), 0.0)


def remove_correction(xy_reduced, params, max_iter=50, tol_mm=1e-10):
    """Solve b + correction(b) = xy_reduced for b by Newton's method.

    Returns (b, converged): converged is False where the step did not fall below tol_mm
    within max_iter iterations (the value there is the last iterate, not to be trusted).
    Points stop iterating once converged, so one hard point does not slow the others.
    """
    target = np.asarray(xy_reduced, dtype=float)
    params = np.asarray(params, dtype=float)
    shape = np.broadcast_shapes(target.shape[:-1], params.shape[:-1])
    target = np.broadcast_to(target, shape + (2,)).reshape(-1, 2)
    params = np.broadcast_to(params, shape + (params.shape[-1],)).reshape(-1, params.shape[-1])
    b = target - correction(target, params)
    converged = np.zeros(len(target), dtype=bool)
    active = np.arange(len(target))
    for _ in range(max_iter):
        bb, pp = b[active], params[active]
        residual = bb + correction(bb, pp) - target[active]
        step = _solve_2x2(dcorrection_db(bb, pp) + np.eye(2), residual)
        step = np.where(np.isfinite(step), step, 0.0)
        b[active] = bb - step
        done = np.linalg.norm(step, axis=-1) < tol_mm
        converged[active[done]] = True
        active = active[~done]
        if not len(active):
            break
    final = np.linalg.norm(b + correction(b, params) - target, axis=-1)
    ok = converged & (final < tol_mm)
    return b.reshape(shape + (2,)), ok.reshape(shape)


# The paper's lens: the equisolid Nikkor 8 mm of its Table 2 (spatial resection), mm units.
PAPER_LENS = {"c": 7.9983, "x0": -0.1411, "y0": -0.0214, "A1": 0.146e-4, "A2": 1.845e-6,
              "A3": -5.075e-9}
