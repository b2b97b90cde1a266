"""targets.charuco: a ChArUco board in the run config, checked key by key."""

import pytest

from pipeline import config
from pipeline.errors import ConfigError

BOARD = {"squares_x": 8, "squares_y": 6, "square_m": 0.04, "marker_m": 0.03,
         "dictionary": "DICT_5X5_100"}


def _build(charuco):
    return config.build(config.RunConfig, {"targets": {"charuco": charuco}})


def test_absent_board_is_none_and_a_given_one_is_typed():
    assert config.build(config.RunConfig, {}).targets.charuco is None
    board = _build(BOARD).targets.charuco
    assert (board.squares_x, board.squares_y, board.square_m, board.marker_m) == (8, 6, 0.04, 0.03)
    assert board.dictionary == "DICT_5X5_100" and board.refind and not board.legacy_pattern


@pytest.mark.parametrize("change, message", [
    ({"marker_m": 0.04}, "targets.charuco.marker_m: 0.04 m must be smaller than square_m"),
    ({"squares_x": 1}, "targets.charuco.squares_x: 1 is below the minimum 2"),
    ({"square_m": "4 cm"}, "targets.charuco.square_m: expected a number"),
    ({"dictionary": "DICT_4X4_5O"}, "targets.charuco.dictionary: 'DICT_4X4_5O' is not a "
                                    "cv2.aruco predefined dictionary"),
    ({"dictionary": "DICT_4X4_50", "squares_x": 12, "squares_y": 9},
     "targets.charuco.dictionary: DICT_4X4_50 holds 50 markers; a 12 x 9 board needs 54"),
    ({"marker": 0.03}, "unknown config key 'targets.charuco.marker'; did you mean 'marker_m'"),
])
def test_bad_board_names_the_key(change, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        _build({**BOARD, **change})


def test_template_shows_the_board_keys_commented():
    from pipeline.config_template import template

    text = template()
    assert "  charuco: null  #" in text and "  #   marker_m: 0.045  #" in text
