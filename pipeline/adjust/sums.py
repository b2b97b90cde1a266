"""Sums by index and over contiguous segments: the per-point and per-observation sums of the
normal equations and the covariance.

IndexSums is numpy only; scipy.sparse is imported only for the segment sums and index sums of
the batched products of blocks of many images (_csr), so a block of up to ~60 images never
imports it (0.15 s of CPU, more than all the sums of the 60-image block take in numpy).
"""

import numpy as np


def stable_argsort(key, bound):
    """np.argsort(key, kind="stable") of non-negative int keys below `bound`: with the
    position appended to each key (unique keys), numpy's quicksort gives the same order
    2.5 x faster than its stable sort of int64 (272,000 keys: 10 instead of 26 ms)."""
    key = np.asarray(key, dtype=np.int64)
    if bound * max(len(key), 1) >= 2**62:
        return np.argsort(key, kind="stable")
    return np.argsort(key * len(key) + np.arange(len(key)))


def _csr(data, shape):
    """scipy.sparse.csr_matrix(data, shape), imported only here: for the batched products of
    blocks of many images (its import costs ~0.15 s of CPU, more than all the sums of a
    60-image block take in numpy)."""
    from scipy.sparse import csr_matrix

    return csr_matrix(data, shape=shape)


SUM_CHUNK = 1 << 16  # items per gathered pass of IndexSums: the copy stays in the cache
FEW_COLUMNS = 8      # up to this many values per item, np.bincount per column is faster


class IndexSums:
    """Sums by index, out[t] = sum over the items m with index[m] == t of w_m x_m, in numpy.

    The items are sorted once by (count of their target, target): the targets with c items
    each then own c consecutive sorted items, so their sums are a gather, a reshape to
    (targets, c, ...) and a sum over axis 1 (or a matmul, `products`); np.add.at is ~10 x
    slower, np.add.reduceat over many short segments ~5 x."""

    def __init__(self, index, n):
        index = np.asarray(index)
        counts = np.bincount(index, minlength=n)
        self.index, self.n = index, n
        self.order = stable_argsort(counts[index] * np.int64(n + 1) + index,
                                    (int(counts.max(initial=0)) + 1) * (n + 1))
        self.groups = []  # (c, first sorted item, targets) per count c
        first = 0
        for c in np.unique(counts[counts > 0]):
            targets = np.flatnonzero(counts == c)
            self.groups.append((int(c), first, targets))
            first += int(c) * len(targets)

    def _chunks(self):
        """(c, sorted item range, targets) pieces of at most ~SUM_CHUNK items."""
        for c, first, targets in self.groups:
            step = max(1, SUM_CHUNK // c)
            for t in range(0, len(targets), step):
                part = targets[t:t + step]
                start = first + c * t
                yield c, self.order[start:start + c * len(part)], part

    def __call__(self, weights, values):
        """(n, ...): weights (M,) or None (all 1), values (M, ...)."""
        flat = values.reshape(len(values), int(np.prod(values.shape[1:])))
        if weights is not None:
            flat = flat * weights[:, None]
        if flat.shape[1] <= FEW_COLUMNS:
            out = np.stack([np.bincount(self.index, flat[:, k], self.n)
                            for k in range(flat.shape[1])], axis=1) if flat.shape[1] \
                else np.zeros((self.n, 0))
        else:
            out = np.zeros((self.n, flat.shape[1]))
            for c, items, targets in self._chunks():
                out[targets] = np.take(flat, items, axis=0).reshape(
                    len(targets), c, -1).sum(1)
        return out.reshape((self.n,) + values.shape[1:])

    def products(self, rows, left, right):
        """(n, q, r): sum over each target's items of rows_m[:, left]^T rows_m[:, right],
        rows (M, k, m) (columns `left`, `right`: slices or index arrays): one batched matmul
        over the c k rows of each target (the products per item are never formed)."""
        q, r = (len(np.arange(rows.shape[2])[cols]) for cols in (left, right))
        out = np.zeros((self.n, q, r))
        for _, items, targets in self._chunks():
            part = np.take(rows, items, axis=0).reshape(len(targets), -1, rows.shape[2])
            out[targets] = np.swapaxes(part[:, :, left], 1, 2) @ part[:, :, right]
        return out


def index_sum(index, values, n):
    """(n, ...) sums of values (M, ...) by index (M,), like np.add.at: one sparse matrix
    product (for the batched products of many images: no sort of the index)."""
    flat = values.reshape(len(values), int(np.prod(values.shape[1:])))
    rows = _csr((np.ones(len(index)), (index, np.arange(len(index)))), (n, len(index)))
    return np.asarray(rows @ flat).reshape((n,) + values.shape[1:])


def segment_sum(values, bounds):
    """(S, ...) sums of values (M, ...) over the contiguous segments bounds[s]:bounds[s + 1]
    (bounds (S + 1,), ascending, from 0 to M; empty segments sum to 0). One sparse matrix
    product with the bounds as its row pointer: 10 x faster than np.add.reduceat over the
    many short segments of ray pairs."""
    m = len(values)
    flat = values.reshape(m, int(np.prod(values.shape[1:])))
    rows = _csr((np.ones(m), np.arange(m), np.asarray(bounds) - bounds[0]),
                (len(bounds) - 1, m))
    return np.asarray(rows @ flat).reshape((len(bounds) - 1,) + values.shape[1:])
