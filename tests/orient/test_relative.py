"""Relative orientation on unit rays against exact two-view geometry, rays past 90 degrees."""

import numpy as np
import pytest

from pipeline.orient.geometry import skew
from pipeline.orient.relative import angular_errors, relative_orientation, triangulation_angles
from tests.blocks import box_points, look_rotation


def two_views(rng, n=80):
    """Points all around two cameras 0.8 m apart: half of them beyond 90 deg incidence."""
    points = box_points(rng, n, (4.0, 5.0, 3.0)) - np.array([2.0, 2.5, 1.5])
    r1 = look_rotation((0.2, 0.1, 1.0), roll_rad=0.3)
    r2 = look_rotation((1.0, -0.3, 0.4), roll_rad=-1.0)
    c1, c2 = np.array([0.1, -0.2, 0.0]), np.array([0.6, 0.4, -0.3])
    d1 = (points - c1) @ r1
    d2 = (points - c2) @ r2
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    rel_rot = r1.T @ r2
    rel_t = r1.T @ (c2 - c1)
    return d1, d2, rel_rot, rel_t / np.linalg.norm(rel_t), points, c1, c2


def test_exact_rays_give_exact_orientation_past_90_degrees():
    d1, d2, rot, t, *_ = two_views(np.random.default_rng(1))
    assert (d1[:, 2] > 0).sum() > 20 and (d2[:, 2] > 0).sum() > 20  # behind the image plane
    rel = relative_orientation(d1, d2, np.radians(0.5), rng=np.random.default_rng(0))
    assert rel.ok and rel.inliers.all()
    assert np.allclose(rel.rotation, rot, atol=1e-9)
    assert np.allclose(rel.baseline, t, atol=1e-9)
    assert rel.rms_rad < 1e-10


def test_gross_errors_are_rejected():
    rng = np.random.default_rng(2)
    d1, d2, rot, t, *_ = two_views(rng, n=120)
    wrong = rng.choice(len(d2), 25, replace=False)
    d2 = d2.copy()
    d2[wrong] = d2[rng.permutation(wrong)]  # swapped ids
    d2 += rng.normal(0, 1e-4, d2.shape)
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    rel = relative_orientation(d1, d2, np.radians(0.2), rng=np.random.default_rng(0))
    assert rel.ok
    assert rel.inliers[wrong].sum() <= 1  # a swap of two nearby targets may still fit
    assert rel.inliers.sum() >= len(d1) - len(wrong) - 2
    assert np.degrees(np.arccos((np.trace(rel.rotation.T @ rot) - 1) / 2)) < 0.05
    assert np.degrees(np.arccos(rel.baseline @ t)) < 0.2


def test_errors_and_parallax():
    d1, d2, rot, t, points, c1, c2 = two_views(np.random.default_rng(3))
    a, b = points - c1, points - c2
    parallax = np.arccos((a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1))
    assert angular_errors(skew(t) @ rot, d1, d2).max() < 1e-12
    assert np.allclose(triangulation_angles(rot, t, d1, d2), parallax, atol=1e-9)


@pytest.mark.parametrize("n", [0, 11])
def test_too_few_rays_is_a_reasoned_failure(n):
    d1, d2, *_ = two_views(np.random.default_rng(4))
    rel = relative_orientation(d1[:n], d2[:n], 0.01)
    assert not rel.ok and "at least 12" in rel.message
