"""Which image pairs share points, as flat index arrays: the sparsity of the reduced system.

Eliminating a point couples every two images that observe it. For each free point and each
two of its observations i <= j (image a_i <= a_j, i == j included) there is one "ray pair";
ray pairs are sorted by their image pair (a, b), so a sum over the common points of an image
pair is one contiguous segment (segment_sum). Building this once per layout costs one
sort; it replaces a loop over image pairs whose count grows with images^2.

The local columns of an image (6 exterior + k camera unknowns) are split into the image's own
columns (exterior, per-image camera parameters) and the columns shared by every image (a
common camera): only the own ones need pair blocks; the shared ones are summed per point
(sums.IndexSums).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pipeline.adjust.sums import IndexSums, index_sum, segment_sum, stable_argsort

CHUNK = 1 << 19  # ray pairs per product batch: bounds the temporary memory (~100 MB)
LOOP_SEGMENT = 32  # mean ray pairs per image pair from which one BLAS product per pair wins
LOOP_PAIRS = 2000  # up to this many image pairs the loop wins anyway (~10 ms per pass)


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

    @property
    def looped(self):
        """One BLAS product per image pair (few images, or pairs sharing many points each),
        else batched products and segment sums (many images: a Python loop over 500,000
        pairs is slower than numpy's batched matmul of 6 x 3 matrices). A block of up to
        ~60 images always loops, so it never imports scipy.sparse (sums.py): the first
        stage's sample of the 60-image block has 8 ray pairs per image pair."""
        return bool(self.n_pairs) and (self.segments[-1] >= LOOP_SEGMENT * self.n_pairs
                                       or self.n_pairs <= LOOP_PAIRS)

    @cached_property
    def loop(self):
        """The index arrays of the looped products, built once per plan (LoopRays)."""
        return LoopRays(self)


class LoopRays:
    """The rays of a PairPlan as the looped products use them.

    same: (n_pairs,) the pair is an image with itself, whose rays are (i, i) (an image sees
    a point once); `own_range` (lo, lo + length) where those are contiguous observations (every
    point of the image free) and need no gather; `i`, `j` the rays of the pairs of two images,
    `at` (n_pairs + 1,) their first row (3 per ray) in the gathered arrays (`between`: the
    pairs of two images with their rows); `sums_i`, `sums_j` the sums over the observations
    of rows per ray pair at i, at j."""

    def __init__(self, plan):
        seg = plan.segments
        self.lengths = np.diff(seg)
        self.same = plan.pair_a == plan.pair_b
        self.lo = np.minimum.reduceat(plan.ray_i, seg[:-1])
        hi = np.maximum.reduceat(plan.ray_i, seg[:-1])
        self.own_range = self.same & (hi - self.lo + 1 == self.lengths)
        rays = np.flatnonzero(np.repeat(~self.same, self.lengths))
        self.i, self.j = plan.ray_i[rays], plan.ray_j[rays]
        self.at = 3 * np.concatenate([[0], np.cumsum(np.where(self.same, 0, self.lengths))])
        n_obs = max(int(plan.ray_i.max(initial=-1)), int(plan.ray_j.max(initial=-1))) + 1
        self.sums_i, self.sums_j = IndexSums(self.i, n_obs), IndexSums(self.j, n_obs)
        # (pair, rows) of the pairs of two images as Python ints and slices: the loops over
        # them run ~10 % faster than with numpy scalars
        self.between = [(int(n), slice(int(self.at[n]), int(self.at[n + 1])))
                        for n in np.flatnonzero(~self.same)]

    def own_rays(self, plan, n):
        """Observations of the image pair n = (a, a): a slice where contiguous."""
        if self.own_range[n]:
            return slice(self.lo[n], self.lo[n] + self.lengths[n])
        return plan.ray_i[plan.segments[n]:plan.segments[n + 1]]


def point_groups(obs_point, point_free):
    """[(points (P_m,), observations (P_m, m))] of the free points with m rays, for each m.
    Within a point, observations keep their order (by image)."""
    free = np.flatnonzero(point_free[obs_point])
    order = free[stable_argsort(obs_point[free], len(point_free))]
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
    order = stable_argsort(key, n_images * n_images)
    ray_i, ray_j, key = ray_i[order], ray_j[order], key[order]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if len(key) else np.zeros(0, int)
    return PairPlan(ray_i, ray_j, np.append(first, len(key)), key[first] // n_images,
                    key[first] % n_images)


def _batches(plan):
    """(first pair, last pair + 1) ranges of about CHUNK ray pairs each."""
    cuts = np.searchsorted(plan.segments, np.arange(0, plan.segments[-1], CHUNK))
    cuts = np.unique(np.append(cuts, plan.n_pairs))
    return zip(cuts[:-1], cuts[1:])


def _pair_sums_loop(plan, left, right, out):
    """pair_sums with one BLAS product per image pair; the own-image pairs straight from
    the observations, the others from their gathered ray pairs."""
    loop, (q, r) = plan.loop, (left.shape[2], right.shape[2])
    for n in np.flatnonzero(loop.same):
        i = loop.own_rays(plan, n)
        out[n] = left[i].reshape(-1, q).T @ right[i].reshape(-1, r)
    li = np.take(left, loop.i, axis=0).reshape(-1, q)  # 3 rows per ray pair
    rj = np.take(right, loop.j, axis=0).reshape(-1, r)
    for n, rows in loop.between:
        out[n] = li[rows].T @ rj[rows]


def pair_sums(plan, left, right):
    """(n_pairs, q, r): for each image pair the sum over its ray pairs of left_i^T right_j,
    left (N, 3, q) and right (N, 3, r) per observation: looped or batched (PairPlan.looped)."""
    out = np.empty((plan.n_pairs, left.shape[2], right.shape[2]))
    if plan.looped:
        _pair_sums_loop(plan, left, right, out)
        return out
    for p0, p1 in _batches(plan):
        t0, t1 = plan.segments[p0], plan.segments[p1]
        prod = np.swapaxes(left[plan.ray_i[t0:t1]], 1, 2) @ right[plan.ray_j[t0:t1]]
        out[p0:p1] = segment_sum(prod, plan.segments[p0:p1 + 1])
    return out


def ray_products(plan, x, blocks):
    """(N, 3, q): for each observation i the sum over the rays j of its point of
    x_j B(a_j, a_i), x (N, 3, q), with blocks (n_pairs, q, q) the (a, b) blocks of a
    symmetric matrix B (the (b, a) block is the transpose)."""
    out = np.zeros(x.shape)
    if plan.looped:
        _ray_products_loop(plan, x, blocks, out)
        return out
    for p0, p1 in _batches(plan):
        t0, t1 = plan.segments[p0], plan.segments[p1]
        i, j = plan.ray_i[t0:t1], plan.ray_j[t0:t1]
        b = blocks[np.repeat(np.arange(p0, p1), np.diff(plan.segments[p0:p1 + 1]))]
        out += index_sum(i, x[j] @ np.swapaxes(b, 1, 2), len(x))
        off = i != j
        out += index_sum(j[off], x[i[off]] @ b[off], len(x))
    return out


def _ray_products_loop(plan, x, blocks, out):
    """ray_products with few images: for a pair of two images one BLAS product per
    direction on its gathered rays, summed per observation once; for an image with itself
    one product on its observations (no (T, q, q) gather of the blocks, which cost more
    than all the products)."""
    loop, q = plan.loop, x.shape[2]
    for n in np.flatnonzero(loop.same):  # x_i B(a, a): B(a, a) is symmetric
        i = loop.own_rays(plan, n)
        out[i] += (x[i].reshape(-1, q) @ blocks[n]).reshape(-1, 3, q)
    if not len(loop.i):
        return
    # One direction at a time: two (T, 3, q) arrays at once, not four (250 images: 0.2 GB)
    for source, sums, transpose in ((loop.j, loop.sums_i, True), (loop.i, loop.sums_j, False)):
        xs = np.take(x, source, axis=0).reshape(-1, q)  # 3 rows per ray pair
        to = np.empty_like(xs)
        for n, r in loop.between:  # to i: x_j B(b, a); to j: x_i B(a, b)
            np.matmul(xs[r], blocks[n].T if transpose else blocks[n], out=to[r])
        out[:sums.n] += sums(None, to.reshape(-1, 3, q))
