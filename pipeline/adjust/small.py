"""Batched products of small matrices, as sums over the short contracted axis.

numpy's batched matmul spends ~150 ns per 2 x 3 or 3 x 6 product in per-matrix overhead;
summing the 2 or 3 terms of the contraction as whole-array multiplications costs a few
element operations each: 2-4 x faster for the (N, 2, .) Jacobians of a block.
"""

import numpy as np

CHUNK = 8192  # items per pass: the output and one product temporary stay in the cache


def _contract(terms, shape):
    """sum_k left_k * right_k over the pairs of (broadcasting) arrays `terms(s, e)` yields
    for items s:e, into a new (n, ...) array of `shape`, CHUNK items at a time."""
    out = np.empty(shape)
    for s in range(0, shape[0], CHUNK):
        e = min(s + CHUNK, shape[0])
        part = out[s:e]
        pairs = terms(s, e)
        left, right = next(pairs)
        np.multiply(left, right, out=part)
        tmp = np.empty_like(part)
        for left, right in pairs:
            np.multiply(left, right, out=tmp)
            part += tmp
    return out


def bmm(a, b):
    """a (n, i, k) @ b (n, k, j) for a small k (2 or 3)."""
    shape = (len(a), a.shape[1], b.shape[2])
    return _contract(lambda s, e: ((a[s:e, :, k, None], b[s:e, None, k, :])
                                   for k in range(a.shape[2])), shape)


def tmm(a, b):
    """a^T b per item: a (n, k, i), b (n, k, j) -> (n, i, j), for a small k."""
    shape = (len(a), a.shape[2], b.shape[2])
    return _contract(lambda s, e: ((a[s:e, k, :, None], b[s:e, k, None, :])
                                   for k in range(a.shape[1])), shape)


def tmv(a, v):
    """a^T v per item: a (n, k, i), v (n, k) -> (n, i), for a small k."""
    shape = (len(a), a.shape[2])
    return _contract(lambda s, e: ((a[s:e, k, :], v[s:e, k, None])
                                   for k in range(a.shape[1])), shape)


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
