"""Calibration on boards: coded targets, uncoded dots named through the layouts, scale."""

import dataclasses

import numpy as np
import pytest

from pipeline.boards.block import adjust_on_boards
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block, split_coded


@pytest.fixture(scope="module")
def run():
    bb = board_block(np.random.default_rng(7), noise_px=0.1)
    coded, unidentified, truth_ids = split_coded(bb.block.observations)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    out = adjust_on_boards(coded, bb.layout, camera, AdjustmentConfig(), unidentified)
    return bb, out, unidentified, truth_ids


def test_uncoded_dots_named_without_a_wrong_id(run):
    bb, out, unidentified, truth_ids = run
    truth = dict(zip(unidentified.ids, truth_ids))
    obs = out.observations
    # named rows are appended after the coded ones, in order of the discs they came from
    n_coded = len(obs) - out.results.survey["boards"]["dots_named"]["named"]
    named = list(zip(obs.images[n_coded:], obs.ids[n_coded:], map(tuple, obs.uv_px[n_coded:])))
    by_uv = {(img, tuple(uv)): p for img, p, uv in zip(unidentified.images, unidentified.ids,
                                                         map(tuple, unidentified.uv_px))}
    wrong = [p for img, p, uv in named if truth[by_uv[(img, uv)]] != p]
    assert not wrong
    assert len(named) >= 0.95 * len(unidentified)


def test_scale_and_camera_from_the_boards(run):
    bb, out, _, _ = run
    data = out.results.to_json()
    assert data["scale"] == "boards"
    for name, truth in zip(PARAM_NAMES, TRUTH_PARAMS):
        entry = data["interior"]["common"][name]
        assert abs(entry["value"] - truth) < 3.5 * entry["std"], name
    # Distances between points of different boards are the truth's (the layout's metre).
    truth = dict(zip(bb.block.reference.ids, bb.block.reference.xyz_m))
    ids = [p for p in data["points"] if p in truth]
    xyz = np.array([[data["points"][p][a]["value"] for a in "XYZ"] for p in ids])
    t = np.array([truth[p] for p in ids])
    i, j = np.triu_indices(len(ids), 1)
    far = np.linalg.norm(t[i] - t[j], axis=1) > 2.0
    ratio = np.linalg.norm(xyz[i] - xyz[j], axis=1)[far] / np.linalg.norm(t[i] - t[j], axis=1)[far]
    assert abs(np.median(ratio) - 1.0) < 1e-4
    assert set(data["boards"]["boards"]) == set(bb.layout.names)
