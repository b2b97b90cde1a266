"""Measurements the sensor cannot have made are flagged and left out, not adjusted."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig
from pipeline.errors import InputError
from tests.blocks import room_block


def test_points_off_the_sensor_are_left_out_with_a_warning():
    block = room_block(np.random.default_rng(4), noise_px=0.1)
    obs = block.observations
    uv = obs.uv_px.copy()
    uv[3] = [block.camera.width_px + 40.0, 100.0]
    moved = dataclasses.replace(obs, uv_px=uv)
    result = adjust(moved, block.reference, block.camera, AdjustmentConfig())
    assert result.converged
    assert any("outside the 4500 x 3000 px sensor" in w and f"{obs.images[3]}/{obs.ids[3]}" in w
               for w in result.warnings)
    assert not result.used[3]


def test_a_blunder_of_a_thousand_pixels_is_screened_and_listed():
    block = room_block(np.random.default_rng(5), noise_px=0.1)
    obs = block.observations
    uv = obs.uv_px.copy()
    k = 7
    uv[k, 0] = 4400.0 if uv[k, 0] < 2250 else 100.0  # still on the sensor
    moved = dataclasses.replace(obs, uv_px=uv)
    result = adjust(moved, block.reference, block.camera, AdjustmentConfig(sigma_px=0.1))
    assert result.converged and result.sigma0_px < 0.12
    assert {"image": obs.images[k], "id": obs.ids[k]} in [
        {"image": o["image"], "id": o["id"]} for o in result.outliers]
    # Beyond it only data snooping's usual false alarms at the 3.29 level (w just above it).
    others = [o for o in result.outliers if (o["image"], o["id"]) != (obs.images[k], obs.ids[k])]
    assert all(o["normalized_residual"] < 5 for o in others)


def test_a_sensor_no_image_can_be_oriented_on_is_bad_input_not_an_internal_error():
    # width/height 100000: every start resection fails; the message must say so and point at
    # the camera keys, not crash in the later stages on an empty set of images.
    block = room_block(np.random.default_rng(6), noise_px=0.1)
    huge = dataclasses.replace(block.camera, width_px=100000, height_px=100000)
    with pytest.raises(InputError, match=r"0 of \d+ images got a start orientation.*"
                       r"check camera width_px, height_px") as err:
        adjust(block.observations, block.reference, huge, AdjustmentConfig())
    assert "100000 x 100000 px sensor" in str(err.value)
