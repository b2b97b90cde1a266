"""The 'largest within a budget' table of docs/robustness.md agrees with the checks that
refuse the work (pipeline/limits.py)."""

import pytest

from bench.faults_limits import largest_within
from pipeline import limits
from pipeline.config import CameraConfig
from pipeline.errors import InputError


@pytest.mark.parametrize("gb", [4, 16])
def test_largest_image_within_a_budget_is_the_one_detection_accepts(gb):
    (row,) = largest_within((gb,))
    side = int(row[1].split("(")[1].split()[0])
    limits.check_detection(CameraConfig(width_px=side - 1, height_px=side - 1), gb)
    with pytest.raises(InputError, match="memory_gb"):
        limits.check_detection(CameraConfig(width_px=side + 1, height_px=side + 1), gb)
    observations = int(row[2].replace(",", ""))
    limits.check_adjustment(observations - 1, gb)
    with pytest.raises(InputError):
        limits.check_adjustment(observations + 1, gb)
