"""Small, fast synth configs shared by the synth tests."""

import pytest

from pipeline.synth import build_scene, synth_config, write_block
from tests.synth.small import TINY


@pytest.fixture(scope="session")
def default_scene():
    return build_scene(synth_config())


@pytest.fixture(scope="session")
def tiny_block(tmp_path_factory):
    out = tmp_path_factory.mktemp("block")
    return write_block(synth_config(TINY), out, jobs=1)
