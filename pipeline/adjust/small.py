"""Batched products of small matrices, as sums over the short contracted axis.

numpy's batched matmul spends ~150 ns per 2 x 3 or 3 x 6 product in per-matrix overhead;
summing the 2 or 3 terms of the contraction as whole-array multiplications costs a few
element operations each: 2-4 x faster for the (N, 2, .) Jacobians of a block.
"""

import numpy as np


def bmm(a, b):
    """a (..., i, k) @ b (..., k, j) for a small k (2 or 3)."""
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for k in range(1, a.shape[-1]):
        out += a[..., :, k, None] * b[..., None, k, :]
    return out


def tmm(a, b):
    """a^T b per item: a (..., k, i), b (..., k, j) -> (..., i, j), for a small k."""
    out = a[..., 0, :, None] * b[..., 0, None, :]
    for k in range(1, a.shape[-2]):
        out += a[..., k, :, None] * b[..., k, None, :]
    return out


def tmv(a, v):
    """a^T v per item: a (..., k, i), v (..., k) -> (..., i), for a small k."""
    out = a[..., 0, :] * v[..., 0, None]
    for k in range(1, a.shape[-2]):
        out += a[..., k, :] * v[..., k, None]
    return out


def inverse_sym3(m):
    """Inverse of symmetric 3 x 3 matrices (..., 3, 3) by cofactors; LinAlgError if one
    is singular (like np.linalg.inv)."""
    a, b, c = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    d, e, f = m[..., 1, 1], m[..., 1, 2], m[..., 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not np.all(det != 0) or not np.all(np.isfinite(det)):
        raise np.linalg.LinAlgError("singular 3 x 3 block")
    inv = 1.0 / det
    out = np.empty(m.shape)
    out[..., 0, 0] = c00 * inv
    out[..., 0, 1] = out[..., 1, 0] = c01 * inv
    out[..., 0, 2] = out[..., 2, 0] = c02 * inv
    out[..., 1, 1] = (a * f - c * c) * inv
    out[..., 1, 2] = out[..., 2, 1] = (b * c - a * e) * inv
    out[..., 2, 2] = (a * d - b * b) * inv
    return out
