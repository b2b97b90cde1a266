"""Start values of board blocks: chaining and its errors."""

import numpy as np
import pytest

from pipeline.boards.start import board_start
from pipeline.errors import InputError
from pipeline.orient.geometry import similarity_transform
from tests.board_blocks import board_block


@pytest.fixture(scope="module")
def bb():
    return board_block(np.random.default_rng(11))


def test_chained_boards_are_the_truth_up_to_one_motion(bb):
    block = bb.block
    start = board_start(block.observations, bb.layout, block.camera)
    assert set(start.poses) == set(bb.layout.names) and not start.left_out
    assert start.datum not in set(start.rigid.values())
    truth = dict(zip(block.reference.ids, block.reference.xyz_m))
    ref = start.reference
    fit = similarity_transform(ref.xyz_m, np.array([truth[p] for p in ref.ids]))
    moved = fit[0] * ref.xyz_m @ fit[1].T + fit[2]
    # Exact observations but the nominal camera (no distortion: degrees at the rim): start
    # values within a decimetre or two in a 4 x 5 m room, which the bundle corrects.
    assert np.abs(moved - np.array([truth[p] for p in ref.ids])).max() < 0.25
    assert fit[0] == pytest.approx(1.0, abs=0.1)


def _board_of(obs):
    return np.array([p.split(".")[0] for p in obs.ids])


def test_board_seen_in_one_image_is_an_error(bb):
    obs = bb.block.observations
    board, images = _board_of(obs), np.array(obs.images)
    keep = (board != "S3") | (images == images[board == "S3"][0])
    with pytest.raises(InputError, match=r"fewer than two images of board 'S3'"):
        board_start(obs.subset(keep), bb.layout, bb.block.camera)


def test_board_not_linked_to_the_others_is_an_error(bb):
    obs = bb.block.observations
    board, images = _board_of(obs), np.array(obs.images)
    alone = np.isin(images, ["img00", "img01", "img02"])
    keep = np.where(alone, board == "S1", board != "S1")
    with pytest.raises(InputError, match=r"no image links board 'S1' to the others"):
        board_start(obs.subset(keep), bb.layout, bb.block.camera)
