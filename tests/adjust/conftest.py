"""Shared synthetic blocks (tests.blocks): built once per test session."""

import numpy as np
import pytest

from tests.blocks import room_block


@pytest.fixture(scope="session")
def exact_block():
    """Ten fisheye stations in a 4 x 5 x 3 m room, 140 targets, no noise."""
    return room_block(np.random.default_rng(0))
