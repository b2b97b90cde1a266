"""Robust resection on unit rays and forward intersection against known truth."""

import numpy as np
import pytest

from pipeline.camera import Camera, rotation_matrix
from pipeline.orient.ransac_many import ransac_many
from pipeline.orient.resect_many import resect_many, spread_subset
from pipeline.orient.resection import (
    ResectionEstimate,
    forward_intersection,
    p3p,
    refine_exterior,
    robust_resection,
)
from tests.blocks import TRUTH_PARAMS, room_block


def camera(params=TRUTH_PARAMS):
    return Camera("equisolid", 4500, 3000, 0.008, params)


def image_data(block, j):
    name = block.image_names[j]
    index = block.reference.index()
    pick = np.array([i == name for i in block.observations.images])
    ids = np.array(block.observations.ids)[pick]
    return block.observations.uv_px[pick], block.reference.xyz_m[[index[i] for i in ids]]


def images_with_gross_errors(block, rng, count, low_px):
    """Per image (uv, points) with count(image index, points) of its uv moved by low_px to
    300 px in u and v, and the moved rows."""
    uvs, pts, bad = [], [], []
    for j in range(len(block.image_names)):
        uv, points = image_data(block, j)
        uv = uv.copy()
        out = rng.choice(len(uv), count(j, len(uv)), replace=False)
        uv[out] += rng.uniform(low_px, 300, (len(out), 2)) * rng.choice([-1, 1], (len(out), 2))
        uvs.append(uv), pts.append(points), bad.append(out)
    return uvs, pts, bad


def test_p3p_recovers_random_poses():
    rng = np.random.default_rng(1)
    rot = rotation_matrix(rng.uniform(-3, 3, (200, 3)))
    centre = rng.normal(size=(200, 3))
    points = centre[:, None] + rng.normal(size=(200, 3, 3)) * 3
    d = np.einsum("tji,tnj->tni", rot, points - centre[:, None])  # any direction, also > 90 deg
    r, c, ok = p3p(d / np.linalg.norm(d, axis=-1, keepdims=True), points)
    err = (np.linalg.norm(c - centre[:, None], axis=-1)
           + np.linalg.norm(r - rot[:, None], axis=(2, 3)))
    assert np.where(ok, err, np.inf).min(1).max() < 1e-6


@pytest.mark.parametrize("j", range(10))  # up, down, horizontal incl. gimbal lock, oblique
def test_robust_resection_every_attitude_with_outliers(j):
    rng = np.random.default_rng(j)
    block = room_block(rng, noise_px=0.2)
    uv, points = image_data(block, j)
    uv = uv.copy()
    bad = rng.choice(len(uv), 10, replace=False)
    uv[bad] += rng.uniform(50, 300, (10, 2)) * rng.choice([-1, 1], (10, 2))
    est = robust_resection(uv, points, camera(), rng=np.random.default_rng(0), threshold_px=3.0)
    assert est.ok, est.message
    assert not est.inliers[bad].any()
    assert est.inliers.sum() >= len(uv) - 10 - 2
    assert est.rms_px < 0.5
    assert np.abs(est.exterior[:3] - block.exteriors[j, :3]).max() < 2e-3
    assert np.abs(est.rotation - rotation_matrix(block.exteriors[j, 3:])).max() < 1e-3


def test_resection_failure_is_data():
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0.0]])  # collinear
    uv = np.array([[2000, 1500], [2100, 1500], [2200, 1500], [2300, 1500], [2400, 1500.0]])
    est = robust_resection(uv, pts, camera(), rng=np.random.default_rng(0))
    assert not est.ok and "collinear" in est.message
    est = robust_resection(uv[:3], pts[:3], camera(), rng=np.random.default_rng(0))
    assert not est.ok and "at least 4" in est.message


def test_refine_exterior_from_a_rough_start():
    block = room_block(np.random.default_rng(3))
    uv, points = image_data(block, 6)
    start = block.exteriors[6] + np.array([0.2, -0.1, 0.15, 0.05, -0.04, 0.06])
    est = refine_exterior(uv, points, camera(), start)
    assert est.ok and est.rms_px < 1e-6
    assert np.abs(est.exterior[:3] - block.exteriors[6, :3]).max() < 1e-8


def test_forward_intersection():
    rng = np.random.default_rng(5)
    points = rng.uniform(-2, 2, (50, 3))
    centres = np.array([[0, 0, 5.0], [3, 0, 5], [0, 3, 5], [-3, -3, 0]])
    index = np.repeat(np.arange(50), 4)
    c = np.tile(centres, (50, 1))
    est, ok = forward_intersection(points[index] - c, c, index, 50)
    assert ok.all() and np.abs(est - points).max() < 1e-10
    _, ok = forward_intersection(c - points[index], c, index, 50)  # rays pointing away
    assert not ok.any()


def test_resect_many_is_robust_resection_for_every_image():
    """All images of a block at once, with outliers in each, a failing image among them and
    a refinement limited to 40 points: each pose as robust_resection finds it (to the
    precision of its stopping rule), the failure with its reason."""
    rng = np.random.default_rng(11)
    block = room_block(rng, noise_px=0.2)
    uvs, pts, bad = images_with_gross_errors(block, rng, lambda j, n: 8, 50)
    collinear = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0.0]])
    uvs.insert(3, np.array([[2000, 1500], [2100, 1500], [2200, 1500], [2300, 1500.0],
                            [2400, 1500]]))
    pts.insert(3, collinear)
    bounds = np.concatenate([[0], np.cumsum([len(u) for u in uvs])])
    found = resect_many(np.concatenate(uvs), np.concatenate(pts), bounds, camera(),
                        np.random.default_rng(0), 3.0, 40, 1e-12)
    assert not found[3].ok and "collinear" in found[3].message
    assert [len(f.inliers) for f in found] == [len(u) for u in uvs]
    del found[3], uvs[3], pts[3]
    for j, est in enumerate(found):
        alone = robust_resection(uvs[j], pts[j], camera(), rng=np.random.default_rng(0),
                                 threshold_px=3.0, max_refine=40)
        assert est.ok, est.message
        assert not est.inliers[bad[j]].any() and est.rms_px < 0.5
        np.testing.assert_array_equal(est.inliers, alone.inliers)
        assert np.abs(est.exterior[:3] - block.exteriors[j, :3]).max() < 5e-3
        assert np.abs(est.exterior[:3] - alone.exterior[:3]).max() < 2e-3  # other 40 points
        assert np.abs(est.rotation - alone.rotation).max() < 2e-3


def test_spread_subset_takes_cells_in_rounds():
    """At most max_points per image, all of a smaller image; an image's points are taken one
    per occupied 8 x 8 cell before any cell gives a second (so clusters do not dominate)."""
    rng = np.random.default_rng(2)
    size = np.array([4500, 3000])
    cluster = rng.uniform(0, 300, (400, 2))  # one corner crowded
    uv = np.concatenate([cluster, rng.uniform(0, 1, (100, 2)) * size,  # image 0
                         rng.uniform(0, 1, (30, 2)) * size,  # image 1: fewer than the limit
                         rng.uniform(0, 1, (500, 2)) * size])  # image 2
    image = np.repeat([0, 1, 2], [500, 30, 500])
    rows = spread_subset(uv, image, 3, size, 60, rng)
    assert np.all(np.diff(rows) > 0)
    np.testing.assert_array_equal(np.bincount(image[rows], minlength=3), [60, 30, 60])
    cell = np.minimum((uv / size * 8).astype(int), 7)
    key = (image * 8 + cell[:, 1]) * 8 + cell[:, 0]
    for a in (0, 2):
        mine = image == a
        taken = np.bincount(key[rows][image[rows] == a], minlength=192)
        left = np.bincount(key[mine], minlength=192) - taken
        assert taken[left > 0].min(initial=taken.max()) >= taken.max() - 1
    assert (np.bincount(key[rows][image[rows] == 0], minlength=192) <= 2).all()


def test_ransac_many_settles_clean_images_at_once_and_hands_the_rest_to_ransac():
    """Clean images, one with 45 % gross errors (needs more than one batch: ransac's loop)
    and one with 3 points (ransac's failure): each pose within the minimal sets' precision
    of the truth, no gross error among the inliers."""
    rng = np.random.default_rng(12)
    block = room_block(rng, noise_px=0.2)
    uvs, pts, bad = images_with_gross_errors(block, rng,
                                             lambda j, n: int(0.45 * n) if j == 4 else 0, 100)
    uvs[7], pts[7] = uvs[7][:3], pts[7][:3]
    uv, points = np.concatenate(uvs), np.concatenate(pts)
    bounds = np.concatenate([[0], np.cumsum([len(u) for u in uvs])])
    found = ransac_many(uv, points, bounds, camera(), np.random.default_rng(0), 10.0,
                        camera().unproject_px(uv))
    assert isinstance(found[7], ResectionEstimate) and "at least 4" in found[7].message
    for j, f in enumerate(found):
        if j == 7:
            continue
        (rot, centre), inliers, usable = f
        assert usable.all() and not inliers[bad[j]].any()
        assert inliers.sum() >= len(uvs[j]) - len(bad[j]) - 3
        assert np.abs(centre - block.exteriors[j, :3]).max() < 0.05
        assert np.abs(rot - rotation_matrix(block.exteriors[j, 3:])).max() < 0.02
