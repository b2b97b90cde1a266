"""A noisy room block adjusted once per session, written as a run folder."""

import dataclasses

import numpy as np
import pytest

from bench.uncertainty_mc import block
from pipeline import io
from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    """results.json, observations.csv (equisolid, 190 deg) and equidistant.json of one block."""
    out = tmp_path_factory.mktemp("run")
    b = block("equisolid", 190, np.random.default_rng(1), 0.1)
    settings = AdjustmentConfig()
    io.write_json(out / "results.json", adjust(b.observations, b.reference, b.camera,
                                               settings).to_json())
    io.write_observations(out / "observations.csv", b.observations)
    other = dataclasses.replace(b.camera, model="equidistant")
    io.write_json(out / "equidistant.json", adjust(b.observations, b.reference, other,
                                                   settings).to_json())
    return out
