"""Small dense algebra per item: closed-form inverses of the 3 x 3 point blocks.

Batched products of the small per-observation matrices are numpy's matmul: with numpy 2 it
is 2-3 x faster on the (N, 3, 2) x (N, 2, 6) and (N, 3, 3) x (N, 3, 6) products of a block
than sums of whole-array products over the contracted axis (measured on the 60-image hall
block), which earlier versions used.
"""

import numpy as np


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
