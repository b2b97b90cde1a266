"""A bent ChArUco board through the board machinery (adjustment.board_flex, docs/charuco.md)."""

import argparse
import dataclasses

import numpy as np
import pytest
import yaml

from bench.peers.accuracy import grid_error, truth_lens
from pipeline import io
from pipeline import results as results_file
from pipeline.commands import adjust
from pipeline.synth.charuco import write_charuco_block
from pipeline.synth.config import synth_config
from tests.charuco_block import SETTINGS, truth_camera

FLEX_M = (0.003, -0.002)  # k1, k2: a 0.72 x 0.54 m board bent by 3 and 2 mm
BENT = {**SETTINGS, "charuco": {**SETTINGS["charuco"], "views": 12, "flex_k1_m": FLEX_M[0],
                                "flex_k2_m": FLEX_M[1]}}


def _config(folder, flex, **input_):
    data = yaml.safe_load((folder / "config.yaml").read_text())
    data["adjustment"]["board_flex"] = flex
    data["input"] = {k: str(v) for k, v in input_.items()}
    data["jobs"] = 1
    path = folder / f"config_{flex}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def truth_block(tmp_path_factory):
    """The exact corners of a bent board (no images rendered), with 0.05 px noise."""
    folder = tmp_path_factory.mktemp("charuco_flex")
    write_charuco_block(synth_config(BENT), folder, views=())
    truth = io.read_observations(folder / "truth" / "observations.csv")
    noise = np.random.default_rng(4).normal(0.0, 0.05, truth.uv_px.shape)
    obs = dataclasses.replace(truth, uv_px=truth.uv_px + noise,
                              sigma_px=np.full_like(truth.uv_px, 0.05), extra={})
    io.write_observations(folder / "observations.csv", obs)
    out = {}
    for flex in ("paraboloid", "off"):
        path = _config(folder, flex, observations=folder / "observations.csv")
        assert adjust.main(argparse.Namespace(config=str(path), out=str(folder / flex))) == 0
        out[flex] = results_file.read(folder / flex / "results.json")
    return folder, out


def test_synth_config_of_a_bent_board_estimates_its_flex(truth_block):
    folder, _ = truth_block
    data = yaml.safe_load((folder / "config.yaml").read_text())
    assert data["adjustment"]["board_flex"] == "paraboloid"


def test_bent_charuco_board_flex_and_camera_within_three_std(truth_block):
    folder, out = truth_block
    results = out["paraboloid"]
    bend = results.survey["boards"]["boards"]["charuco"]["flex_m"]
    assert results.survey["boards"]["datum"] == "charuco"
    for truth, term in zip(FLEX_M, ("k1", "k2")):
        assert abs(bend[term]["value"] - truth) < 3 * bend[term]["std"], term
        assert bend[term]["std"] < 0.1 * abs(truth)
    truth = truth_camera(folder)
    for name, estimate in results.interior_common.items():
        assert abs(estimate.value - truth.parameter_dict()[name]) < 3 * estimate.std, name
    assert 0.8 < results.variance_factor < 1.25


def test_flat_model_of_a_bent_board_fits_and_calibrates_worse(truth_block):
    folder, out = truth_block
    assert out["off"].sigma0_px > 1.5 * out["paraboloid"].sigma0_px
    truth = truth_camera(folder)
    grid = {k: grid_error(truth_lens(r.camera_model()), truth, 85.0).rms_px
            for k, r in out.items()}
    assert grid["off"] > 2 * grid["paraboloid"]


@pytest.mark.slow
def test_rendered_bent_board_run_recovers_the_flex(tmp_path):
    """`fisheye run` on rendered images of the bent board (about 60 s)."""
    from pipeline.workflow.run import run_config

    settings = {**BENT, "charuco": {**BENT["charuco"], "views": 6}}
    write_charuco_block(synth_config(settings), tmp_path)
    truth, out = truth_camera(tmp_path), {}
    for flex in ("paraboloid", "off"):
        path = _config(tmp_path, flex, images=tmp_path / "images")
        summary = run_config(path, out=tmp_path / flex)
        assert summary.status == "ok", summary.message
        out[flex] = results_file.read(tmp_path / flex / "results.json")
    bend = out["paraboloid"].survey["boards"]["boards"]["charuco"]["flex_m"]
    for value, term in zip(FLEX_M, ("k1", "k2")):
        assert abs(bend[term]["value"] - value) < 3 * bend[term]["std"], term
    grid = {k: grid_error(truth_lens(r.camera_model()), truth, 85.0) for k, r in out.items()}
    assert grid["paraboloid"].rms_px < 0.1 and grid["paraboloid"].n_failed == 0
    assert grid["off"].rms_px > 3 * grid["paraboloid"].rms_px
