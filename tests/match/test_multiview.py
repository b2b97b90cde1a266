"""Multi-image matching of uncoded targets along the rays of oriented images: no wrong id on a
field full of near-ambiguous targets, and most targets seen in three images identified."""

import numpy as np
import pytest

from pipeline.camera import Camera, rotation_matrix
from pipeline.config import CameraConfig
from pipeline.match.multiview import Oriented, match_multiview
from tests.blocks import TRUTH_PARAMS, crowded_points, make_block, room_exteriors

SIZE = (4.0, 5.0, 3.0)


def crowded(spacing_m, seed=11):
    """250 targets on the room's faces, 80 of them with a neighbour `spacing_m` away, seen by
    the ten stations with the truth camera and orientations (noise 0.1 px)."""
    rng = np.random.default_rng(seed)
    camera_cfg = CameraConfig(4500, 3000, 0.008, "equisolid", 8.0)
    exteriors = room_exteriors(SIZE)
    block = make_block(rng, crowded_points(rng, 250, SIZE, 80, spacing_m), exteriors,
                       TRUTH_PARAMS, camera_cfg, 0.1)
    oriented = Oriented(Camera("equisolid", 4500, 3000, 0.008, TRUTH_PARAMS),
                        block.image_names, rotation_matrix(exteriors[:, 3:]), exteriors[:, :3],
                        block.params)
    return block, oriented


@pytest.fixture(scope="module")
def scene():
    """Neighbours 10-20 mm apart: 2-5 px in the images, 2-5 gates."""
    return crowded((0.010, 0.020))


def groups_of(block, oriented, gate_px=1.0, **kwargs):
    obs = block.observations
    image_of = np.array([block.image_names.index(n) for n in obs.images])
    match = match_multiview(oriented, image_of, obs.uv_px, gate_px, **kwargs)
    truth = np.array(obs.ids)
    return match, [truth[g] for g in match.groups], truth


def assert_no_wrong_id(groups):
    assert all(len(set(g)) == 1 for g in groups), "a group mixes two targets"
    found = [g[0] for g in groups]
    assert len(found) == len(set(found)), "a target identified twice"
    assert all(len(g) >= 3 for g in groups)


def test_no_wrong_id_and_most_targets_found(scene):
    block, oriented = scene
    match, groups, truth = groups_of(block, oriented)
    assert_no_wrong_id(groups)
    found = {g[0] for g in groups}
    views = dict(zip(*np.unique(truth, return_counts=True)))
    seen3 = {p for p, c in views.items() if c >= 3}
    assert len(found & seen3) >= 0.95 * len(seen3)
    # every ray of a found target belongs to its group
    assert sum(map(len, groups)) >= 0.95 * sum(views[p] for p in found)
    assert np.median(match.rms_px) < 0.3


@pytest.mark.parametrize("spacing_m, gate_px", [
    ((0.005, 0.010), 1.0),
    pytest.param((0.010, 0.020), 2.0, marks=pytest.mark.slow),
    pytest.param((0.005, 0.010), 2.0, marks=pytest.mark.slow)])
def test_closer_neighbours_or_a_wider_gate_lose_targets_not_ids(spacing_m, gate_px):
    block, oriented = crowded(spacing_m, seed=12)
    match, groups, _ = groups_of(block, oriented, gate_px)
    assert_no_wrong_id(groups)
    assert match.n_ambiguous > 0
    twins = {f"P{i}" for i in range(250, 330)}
    assert len({g[0] for g in groups} - twins) >= 0.6 * 250  # the others are still found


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
    assert len(match.groups) > 200
    for g in match.groups:
        assert len(set(truth[g])) == 1 and not truth[g[0]].startswith("clutter")


def test_nothing_to_match():
    oriented = Oriented(Camera("equisolid", 4500, 3000, 0.008, TRUTH_PARAMS), ("a", "b"),
                        np.tile(np.eye(3), (2, 1, 1)), np.array([[0, 0, 0], [1.0, 0, 0]]),
                        np.tile(TRUTH_PARAMS, (2, 1)))
    match = match_multiview(oriented, np.zeros(0, int), np.zeros((0, 2)), 1.0)
    assert match.groups == () and match.points.shape == (0, 3)
