"""Which image pairs share points, as flat index arrays: the sparsity of the reduced system.

Eliminating a point couples every two images that observe it. For each free point and each
two of its observations i <= j (image a_i <= a_j, i == j included) there is one "ray pair";
ray pairs are sorted by their image pair (a, b), so a sum over the common points of an image
pair is one contiguous segment (segment_sum). Building this once per layout costs one
sort; it replaces a loop over image pairs whose count grows with images^2.

The local columns of an image (6 exterior + k camera unknowns) are split into the image's own
columns (exterior, per-image camera parameters) and the columns shared by every image (a
common camera): only the own ones need pair blocks; the shared ones are summed per point.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

CHUNK = 1 << 19  # ray pairs per product batch: bounds the temporary memory (~100 MB)


@dataclass(frozen=True)
class PairPlan:
    ray_i: np.ndarray     # (T,) first observation of each ray pair, sorted by image pair
    ray_j: np.ndarray     # (T,) second observation
    segments: np.ndarray  # (n_pairs + 1,) first ray pair of each image pair, and T
    pair_a: np.ndarray    # (n_pairs,) image a of each pair (a <= b)
    pair_b: np.ndarray    # (n_pairs,) image b

    @property
    def n_pairs(self):
        return len(self.pair_a)


def index_sum(index, values, n):
    """(n, ...) sums of values (M, ...) by index (M,): like np.add.at, as one sparse matrix
    product (np.add.at on (M, 3, 16) blocks is ~10 x slower)."""
    flat = values.reshape(len(values), int(np.prod(values.shape[1:])))
    ones = np.ones(len(index))
    summed = csr_matrix((ones, (index, np.arange(len(index)))), shape=(n, len(index))) @ flat
    return np.asarray(summed).reshape((n,) + values.shape[1:])


def segment_sum(values, bounds):
    """(S, ...) sums of values (M, ...) over the contiguous segments bounds[s]:bounds[s + 1]
    (bounds (S + 1,), ascending, from 0 to M; empty segments sum to 0). One sparse matrix
    product with the bounds as its row pointer: 10 x faster than np.add.reduceat over the
    many short segments of ray pairs."""
    m = len(values)
    flat = values.reshape(m, int(np.prod(values.shape[1:])))
    rows = csr_matrix((np.ones(m), np.arange(m), np.asarray(bounds) - bounds[0]),
                      shape=(len(bounds) - 1, m))
    return np.asarray(rows @ flat).reshape((len(bounds) - 1,) + values.shape[1:])


class PointSums:
    """Weighted sums per point, sum over the observations i of point p of w_i x_i, as
    sparse matrix products whose structure (observations sorted by point) is built once:
    the products w_i x_i are never formed as an (N, ...) array."""

    def __init__(self, obs_point, n_points):
        self.order = np.argsort(obs_point, kind="stable")
        self.indptr = np.searchsorted(obs_point[self.order], np.arange(n_points + 1))
        self.shape = (n_points, len(obs_point))

    def __call__(self, weights, values):
        """(P, m): weights (N,), values (N, m)."""
        rows = csr_matrix((weights[self.order], self.order, self.indptr), shape=self.shape)
        return rows @ values


def point_groups(obs_point, point_free):
    """[(points (P_m,), observations (P_m, m))] of the free points with m rays, for each m.
    Within a point, observations keep their order (by image)."""
    free = np.flatnonzero(point_free[obs_point])
    order = free[np.argsort(obs_point[free], kind="stable")]
    points, starts, counts = np.unique(obs_point[order], return_index=True, return_counts=True)
    groups = []
    for m in np.unique(counts):
        pick = counts == m
        groups.append((points[pick], order[starts[pick][:, None] + np.arange(m)]))
    return groups


def build_plan(obs_image, obs_point, point_free, n_images):
    """The PairPlan of observations sorted by image."""
    firsts, seconds = [], []
    for _, obs in point_groups(obs_point, point_free):
        iu, ju = np.triu_indices(obs.shape[1])
        firsts.append(obs[:, iu].ravel())
        seconds.append(obs[:, ju].ravel())
    ray_i = np.concatenate(firsts) if firsts else np.zeros(0, np.int64)
    ray_j = np.concatenate(seconds) if seconds else np.zeros(0, np.int64)
    key = obs_image[ray_i].astype(np.int64) * n_images + obs_image[ray_j]
    order = np.argsort(key, kind="stable")
    ray_i, ray_j, key = ray_i[order], ray_j[order], key[order]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if len(key) else np.zeros(0, int)
    return PairPlan(ray_i, ray_j, np.append(first, len(key)), key[first] // n_images,
                    key[first] % n_images)


def _batches(plan):
    """(first pair, last pair + 1) ranges of about CHUNK ray pairs each."""
    cuts = np.searchsorted(plan.segments, np.arange(0, plan.segments[-1], CHUNK))
    cuts = np.unique(np.append(cuts, plan.n_pairs))
    return zip(cuts[:-1], cuts[1:])


LOOP_SEGMENT = 32  # mean ray pairs per image pair from which one BLAS product per pair wins


def _own_ranges(plan):
    """(lo, contiguous) per image pair: a pair (a, a) holds only the rays (i, i) of image a
    (an image sees a point once); where those are the contiguous observations lo .. lo + len
    (every point of the image free), they need no gather."""
    seg = plan.segments
    lo = np.minimum.reduceat(plan.ray_i, seg[:-1])
    hi = np.maximum.reduceat(plan.ray_i, seg[:-1])
    own = (plan.pair_a == plan.pair_b) & (hi - lo + 1 == np.diff(seg))
    return lo, own


def _pair_sums_loop(plan, left, right, out):
    """pair_sums with one BLAS product per image pair; the own-image pairs straight from
    the observations, the others from their gathered ray pairs."""
    seg, (q, r) = plan.segments, (left.shape[2], right.shape[2])
    lo, own = _own_ranges(plan)
    lengths = np.diff(seg)
    rays = np.flatnonzero(np.repeat(~own, lengths))
    li = left[plan.ray_i[rays]].reshape(-1, q)
    rj = right[plan.ray_j[rays]].reshape(-1, r)
    at = 3 * np.concatenate([[0], np.cumsum(np.where(own, 0, lengths))])
    for n in range(plan.n_pairs):  # rows 3 t .. 3 t' of the gathered ray pairs
        if own[n]:
            i, e = lo[n], lo[n] + lengths[n]
            out[n] = left[i:e].reshape(-1, q).T @ right[i:e].reshape(-1, r)
        else:
            out[n] = li[at[n]:at[n + 1]].T @ rj[at[n]:at[n + 1]]


def pair_sums(plan, left, right):
    """(n_pairs, q, r): for each image pair the sum over its ray pairs of left_i^T right_j,
    left (N, 3, q) and right (N, 3, r) per observation.

    Few images sharing many points each: one matrix product per image pair (BLAS, the loop
    is short). Many images: batched small products and a segment sum (numpy's batched
    matmul of 6 x 3 matrices is slower per product, but a Python loop over 500,000 pairs is
    slower still)."""
    out = np.empty((plan.n_pairs, left.shape[2], right.shape[2]))
    if plan.n_pairs and plan.segments[-1] >= LOOP_SEGMENT * plan.n_pairs:
        _pair_sums_loop(plan, left, right, out)
        return out
    for p0, p1 in _batches(plan):
        t0, t1 = plan.segments[p0], plan.segments[p1]
        prod = np.swapaxes(left[plan.ray_i[t0:t1]], 1, 2) @ right[plan.ray_j[t0:t1]]
        out[p0:p1] = segment_sum(prod, plan.segments[p0:p1 + 1])
    return out


def pair_products(plan, blocks, x):
    """(N, q, 3): for each observation i the sum over the rays j of its point of
    B(a_i, a_j) x_j^T, x (N, 3, q), with blocks (n_pairs, q, q) the (a, b) blocks of a
    symmetric matrix B (the (b, a) block is the transpose)."""
    out = np.zeros((len(x), blocks.shape[1], 3))
    if plan.n_pairs and plan.segments[-1] >= LOOP_SEGMENT * plan.n_pairs:
        _pair_products_loop(plan, blocks, x, out)
        return out
    for p0, p1 in _batches(plan):
        t0, t1 = plan.segments[p0], plan.segments[p1]
        i, j = plan.ray_i[t0:t1], plan.ray_j[t0:t1]
        b = blocks[np.repeat(np.arange(p0, p1), np.diff(plan.segments[p0:p1 + 1]))]
        out += index_sum(i, b @ np.swapaxes(x[j], 1, 2), len(x))
        off = i != j
        out += index_sum(j[off], np.swapaxes(b[off], 1, 2) @ np.swapaxes(x[i[off]], 1, 2),
                         len(x))
    return out


def _pair_products_loop(plan, blocks, x, out):
    """pair_products with few images: one BLAS product per image pair and direction into
    one array of all ray pairs, summed per observation once (no (T, q, q) gather of the
    blocks, which cost more than all the products)."""
    q, seg = x.shape[2], plan.segments
    off = plan.ray_i != plan.ray_j
    for rows, cols, transpose in ((plan.ray_i, plan.ray_j, False),
                                  (plan.ray_j[off], plan.ray_i[off], True)):
        xs = x[cols].reshape(-1, q)  # 3 rows per ray pair
        y = np.empty_like(xs)
        at = 3 * np.concatenate([[0], np.cumsum(np.diff(seg) * (plan.pair_a != plan.pair_b)
                                                if transpose else np.diff(seg))])
        for n in range(plan.n_pairs):  # B x_j^T per ray is (x_j B^T)^T
            if at[n + 1] > at[n]:
                b = blocks[n] if transpose else blocks[n].T
                np.matmul(xs[at[n]:at[n + 1]], b, out=y[at[n]:at[n + 1]])
        out += np.swapaxes(index_sum(rows, y.reshape(-1, 3, q), len(x)), 1, 2)
