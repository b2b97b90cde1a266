"""Ray pairs of the reduced system against brute-force sums over points and image pairs."""

import numpy as np
import pytest

from pipeline.adjust import pairs, sums


def random_block(rng, n_images=7, n_points=60):
    seen = rng.random((n_images, n_points)) < 0.5
    seen[:2] = True  # every point in at least two images
    img, pt = np.nonzero(seen)  # sorted by image, then point
    free = rng.random(n_points) < 0.9
    return img, pt, free


@pytest.mark.parametrize("all_free", [True, False])
@pytest.mark.parametrize("loop", [True, False])
def test_pair_sums_and_products_match_brute_force(monkeypatch, loop, all_free):
    rng = np.random.default_rng(1)
    img, pt, free = random_block(rng)
    free |= all_free  # all free: the own-image pairs are contiguous observations
    monkeypatch.setattr(pairs, "LOOP_SEGMENT", 1 if loop else 10**9)
    monkeypatch.setattr(pairs, "LOOP_PAIRS", 10**9 if loop else 0)
    monkeypatch.setattr(pairs, "CHUNK", 50)  # several batches, cut at image pairs
    plan = pairs.build_plan(img, pt, free, 7)
    left, right = rng.normal(size=(len(img), 3, 4)), rng.normal(size=(len(img), 3, 5))
    expected = {}
    for i in range(len(img)):
        for j in range(len(img)):
            if pt[i] == pt[j] and free[pt[i]] and img[i] <= img[j] and (img[i] < img[j] or i == j):
                key = (img[i], img[j])
                expected[key] = expected.get(key, 0) + left[i].T @ right[j]
    assert sorted(expected) == list(zip(plan.pair_a, plan.pair_b))
    got = pairs.pair_sums(plan, left, right)
    for n, key in enumerate(zip(plan.pair_a, plan.pair_b)):
        np.testing.assert_allclose(got[n], expected[key])
    # products with a symmetric matrix given by its (a <= b) blocks
    sym = rng.normal(size=(28, 28))
    sym = sym + sym.T
    blocks = np.array([sym[4 * a:4 * a + 4, 4 * b:4 * b + 4]
                       for a, b in zip(plan.pair_a, plan.pair_b)])
    x = rng.normal(size=(len(img), 3, 4))
    want = np.zeros((len(img), 3, 4))
    for i in range(len(img)):
        for j in range(len(img)):
            if pt[i] == pt[j] and free[pt[i]]:
                a, b = img[i], img[j]
                want[i] += x[j] @ sym[4 * b:4 * b + 4, 4 * a:4 * a + 4]
    np.testing.assert_allclose(pairs.ray_products(plan, x, blocks), want, atol=1e-12)


def test_segment_sum_and_point_sums_match_add_at():
    rng = np.random.default_rng(2)
    values = rng.normal(size=(40, 3, 2))
    bounds = np.array([0, 5, 5, 17, 40])  # one empty segment
    want = np.stack([values[a:b].sum(0) for a, b in zip(bounds[:-1], bounds[1:])])
    np.testing.assert_allclose(sums.segment_sum(values, bounds), want, atol=1e-12)
    np.testing.assert_allclose(sums.segment_sum(values[5:17], bounds[1:3]), want[1:2],
                               atol=1e-12)  # bounds need not start at 0
    index = rng.integers(0, 9, 40)
    index[index == 4] = 5  # a point without observations sums to 0
    weights, x = rng.normal(size=40), rng.normal(size=(40, 6))
    want = np.zeros((9, 6))
    np.add.at(want, index, weights[:, None] * x)
    np.testing.assert_allclose(sums.IndexSums(index, 9)(weights, x), want, atol=1e-12)


def test_stable_argsort_is_numpys_stable_order():
    rng = np.random.default_rng(3)
    key = rng.integers(0, 50, 1000)  # many ties: their order is the items' order
    np.testing.assert_array_equal(sums.stable_argsort(key, 50),
                                  np.argsort(key, kind="stable"))
    np.testing.assert_array_equal(sums.stable_argsort(key, 2**62),  # too large to append
                                  np.argsort(key, kind="stable"))
