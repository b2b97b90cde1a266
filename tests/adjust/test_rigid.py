"""Rigid boards in the bundle (pipeline/adjust/rigid.py) against the truth of board blocks."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import rigid
from pipeline.adjust.engine import adjust
from pipeline.adjust.normal import linearise
from pipeline.adjust.prepare import prepare
from pipeline.boards.start import board_start
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig
from pipeline.orient.geometry import similarity_transform
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block

SETTINGS = AdjustmentConfig(datum="control")


def _adjusted(bb, noise_seed=None, **kw):
    block = bb.block
    camera = dataclasses.replace(block.camera, c_mm=block.camera.c_mm * 1.2)
    start = board_start(block.observations, bb.layout, camera)
    settings = dataclasses.replace(SETTINGS, **kw)
    return start, adjust(block.observations, start.reference, camera, settings,
                         boards=start.rigid)


@pytest.fixture(scope="module")
def exact():
    bb = board_block(np.random.default_rng(3))
    return bb, *_adjusted(bb, outlier_rejection=False)


def test_exact_block_recovers_the_camera_and_the_board_shapes(exact):
    bb, start, result = exact
    data = result.to_json()
    assert data["sigma0_px"] < 1e-5
    for name, truth in zip(PARAM_NAMES, TRUTH_PARAMS):
        assert data["interior"]["common"][name]["value"] == pytest.approx(truth, abs=1e-7 + 1e-6
                                                                           * abs(truth))
    # The whole block equals the truth after one rigid motion (datum: a board, scale: layouts).
    truth = dict(zip(bb.block.reference.ids, bb.block.reference.xyz_m))
    ids = result.point_ids
    fit = similarity_transform(result.points_m, np.array([truth[p] for p in ids]))
    assert fit[0] == pytest.approx(1.0, abs=1e-9)
    moved = fit[0] * result.points_m @ fit[1].T + fit[2]
    assert np.abs(moved - np.array([truth[p] for p in ids])).max() < 1e-7


def test_datum_board_is_fixed_and_rigid_boards_have_pose_unknowns(exact):
    bb, start, result = exact
    layout = result.layout
    assert len(layout.board_names) == len(bb.layout.names) - 1
    assert start.datum not in layout.board_names
    n_cam = len(layout.estimated)
    assert layout.n_cam == n_cam + 6 * len(layout.board_names)
    assert not layout.point_free.any()  # every point on a board
    # The datum board's points keep their layout coordinates exactly.
    ids, xyz = bb.layout.of(start.datum)
    index = {p: i for i, p in enumerate(result.point_ids)}
    seen = [k for k, p in enumerate(ids) if p in index]
    got = result.points_m[[index[ids[k]] for k in seen]]
    assert np.abs(got - xyz[seen]).max() == 0.0


def test_noisy_block_sigma0_and_camera_within_three_std():
    bb = board_block(np.random.default_rng(5), noise_px=0.1)
    _, result = _adjusted(bb)
    data = result.to_json()
    assert 0.085 < data["sigma0_px"] < 0.115
    for name, truth in zip(PARAM_NAMES, TRUTH_PARAMS):
        entry = data["interior"]["common"][name]
        assert abs(entry["value"] - truth) < 3.5 * entry["std"], name
    # Board points get their precision from their board's pose; the datum board has none.
    std = np.array([[p[a]["std"] for a in "XYZ"] for p in data["points"].values()])
    on_rigid = np.array([pid in result.layout.point_ids and
                         result.layout.point_board[result.layout.point_ids.index(pid)] >= 0
                         for pid in data["points"]])
    assert (std[on_rigid] > 0).all() and (std[~on_rigid] == 0).all()
    # No board pose among the camera-parameter correlations.
    assert not any("board" in c["a"] + c["b"] for c in data["correlations"])


def test_board_jacobian_matches_finite_differences(exact):
    bb, start, _ = exact
    block = bb.block
    layout, state, _ = prepare(block.observations, start.reference, block.camera, SETTINGS)
    layout, state = rigid.attach(layout, state, start.rigid)
    lin = linearise(layout, state)
    cols = rigid.pose_columns(layout)
    k = 6 + len(layout.estimated)
    for j in (0, len(layout.board_names) - 1):
        for q in range(6):
            step = np.zeros(layout.n_reduced)
            h = 1e-7
            step[cols[j, q]] = h
            plus = linearise(layout, state.updated(layout, step, np.zeros_like(state.points)))
            numeric = -(plus.residual_px - lin.residual_px) / h  # residual = observed - model
            analytic = lin.jr[:, :, k + 6 * j + q] * layout.sigma_px
            assert np.abs(numeric - analytic).max() < 1e-3 * max(np.abs(analytic).max(), 1.0)


@pytest.mark.parametrize("interior", ["per_image_io", "per_image"])
def test_rigid_boards_with_per_image_interior(interior):
    bb = board_block(np.random.default_rng(5), noise_px=0.1)
    _, result = _adjusted(bb, interior=interior)
    data = result.to_json()
    assert 0.085 < data["sigma0_px"] < 0.115
    per_image = data["interior"]["per_image"]
    assert len(per_image) == len(bb.block.observations.image_names())
    for values in per_image.values():
        assert abs(values["c"]["value"] - TRUTH_PARAMS[0]) < 4 * values["c"]["std"]
