"""Run stages say when a configured setting cannot apply."""

import logging
from pathlib import Path

from pipeline import config
from pipeline.workflow import stages

REFERENCE = Path(__file__).resolve().parents[2] / "sample_images" / "reference.csv"


def _cfg(flex):
    return config.build(config.RunConfig, {
        "camera": {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012},
        "input": {"reference": str(REFERENCE)},
        "adjustment": {"board_flex": flex}})


def test_board_flex_with_a_surveyed_reference_is_reported_unused(caplog):
    with caplog.at_level(logging.WARNING):
        reference = stages.read_reference(_cfg("paraboloid"))
    assert len(reference.ids) > 100
    assert "adjustment.board_flex not used" in caplog.text


def test_no_warning_without_board_flex(caplog):
    with caplog.at_level(logging.WARNING):
        stages.read_reference(_cfg("off"))
    assert "board_flex" not in caplog.text
