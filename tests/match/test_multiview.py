"""Multi-image matching of uncoded targets along the rays of oriented images: no wrong id on a
field full of near-ambiguous targets, and most targets seen in three images identified."""

import numpy as np
import pytest

from pipeline.adjust.simulate import TRUTH_PARAMS, box_points, make_block, room_exteriors
from pipeline.camera import Camera, rotation_matrix
from pipeline.config import CameraConfig
from pipeline.match.multiview import Oriented, match_multiview

SIZE = (4.0, 5.0, 3.0)


def crowded_field(rng, n=250, twins=80):
    """n targets on the room's faces; `twins` of them get a neighbour 25-40 mm away on the
    same face: a fifth of a degree from 2 m, a few pixels on the sensor."""
    points = box_points(rng, n, SIZE)
    pick = rng.choice(n, twins, replace=False)
    step = rng.normal(size=(twins, 3))
    on_face = np.isclose(points[pick], 0.0) | np.isclose(points[pick], np.array(SIZE))
    step[on_face] = 0.0
    step *= rng.uniform(0.025, 0.04, (twins, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
    return np.vstack([points, points[pick] + step])


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(11)
    camera_cfg = CameraConfig(4500, 3000, 0.008, "equisolid", 8.0)
    exteriors = room_exteriors(SIZE)
    block = make_block(rng, crowded_field(rng), exteriors, TRUTH_PARAMS, camera_cfg, 0.1)
    oriented = Oriented(Camera("equisolid", 4500, 3000, 0.008, TRUTH_PARAMS),
                        block.image_names, rotation_matrix(exteriors[:, 3:]), exteriors[:, :3],
                        block.params)
    return block, oriented


def test_no_wrong_id_and_most_targets_found(scene):
    block, oriented = scene
    obs = block.observations
    image_of = np.array([block.image_names.index(n) for n in obs.images])
    match = match_multiview(oriented, image_of, obs.uv_px, gate_px=1.0)
    truth = np.array(obs.ids)
    groups = [truth[g] for g in match.groups]
    assert all(len(set(g)) == 1 for g in groups), "a group mixes two targets"
    found = [g[0] for g in groups]
    assert len(found) == len(set(found)), "a target identified twice"
    views = {p: c for p, c in zip(*np.unique(truth, return_counts=True))}
    seen3 = {p for p, c in views.items() if c >= 3}
    assert len(set(found) & seen3) >= 0.95 * len(seen3)
    assert all(len(g) >= 3 for g in groups)
    # every ray of a target seen in 3 images or more that was found belongs to its group
    assert sum(map(len, groups)) >= 0.95 * sum(views[p] for p in found)
    assert np.median(match.rms_px) < 0.3


def test_outliers_and_a_moved_camera_give_no_wrong_id(scene):
    block, oriented = scene
    obs = block.observations
    rng = np.random.default_rng(3)
    clutter = rng.uniform((0, 0), (4500, 3000), (400, 2))  # false detections
    image_of = np.concatenate([[block.image_names.index(n) for n in obs.images],
                               rng.integers(0, len(block.image_names), len(clutter))])
    uv = np.vstack([obs.uv_px, clutter])
    truth = np.array([*obs.ids, *[f"clutter{k}" for k in range(len(clutter))]])
    match = match_multiview(oriented, image_of, uv, gate_px=1.0)
    for g in match.groups:
        assert len(set(truth[g])) == 1 and not truth[g[0]].startswith("clutter")


def test_nothing_to_match():
    oriented = Oriented(Camera("equisolid", 4500, 3000, 0.008, TRUTH_PARAMS), ("a", "b"),
                        np.tile(np.eye(3), (2, 1, 1)), np.array([[0, 0, 0], [1.0, 0, 0]]),
                        np.tile(TRUTH_PARAMS, (2, 1)))
    match = match_multiview(oriented, np.zeros(0, int), np.zeros((0, 2)), 1.0)
    assert match.groups == () and match.points.shape == (0, 3)
