"""Board flex in the bundle (pipeline/adjust/flex.py) against boards bent by a known paraboloid."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import flex
from pipeline.adjust.engine import adjust
from pipeline.adjust.normal import linearise
from pipeline.adjust.prepare import prepare
from pipeline.adjust.rigid import attach
from pipeline.boards.block import adjust_on_boards
from pipeline.boards.start import board_start
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig
from pipeline.report.html import _summary
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block

SETTINGS = AdjustmentConfig(datum="control")
FLEX_M = np.random.default_rng(11).uniform(-2e-3, 2e-3, (8, 2))  # sag of 8 A4-size sheets


def _block(noise_px):
    bb = board_block(np.random.default_rng(5), noise_px=noise_px, flex_m=FLEX_M)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    return bb, camera, board_start(bb.block.observations, bb.layout, camera)


def _truth(bb):
    return {name: FLEX_M[k] for k, name in enumerate(bb.layout.names)}


@pytest.fixture(scope="module")
def noisy():
    bb, camera, start = _block(0.1)
    on = adjust(bb.block.observations, start.reference, camera, SETTINGS, boards=start.rigid,
                flex=bb.layout)
    off = adjust(bb.block.observations, start.reference, camera, SETTINGS, boards=start.rigid)
    return bb, start, on, off


def test_flex_of_every_board_recovered_within_three_std(noisy):
    bb, start, on, _ = noisy
    est = flex.estimates(on.layout, on.state, on.cov)
    assert set(est) == set(bb.layout.names)  # the datum board flexes too
    assert start.datum in est and start.datum not in on.layout.board_names
    for name, truth in _truth(bb).items():
        for i, term in enumerate(flex.TERMS):
            e = est[name][term]
            assert 0 < e["std"] < 2e-4
            assert abs(e["value"] - truth[i]) < 3 * e["std"], (name, term)


def test_camera_within_three_std_and_sigma0_with_flex(noisy):
    _, _, on, _ = noisy
    data = on.to_json()
    assert 0.09 < data["sigma0_px"] < 0.11
    for name, truth in zip(PARAM_NAMES, TRUTH_PARAMS):
        entry = data["interior"]["common"][name]
        assert abs(entry["value"] - truth) < 3 * entry["std"], name
    # The datum board's targets now have a precision (their flex is estimated), but for its
    # four corners (u, v = +-1), which the paraboloid leaves in the layout's plane.
    std = np.array([[p[a]["std"] for a in "XYZ"] for p in data["points"].values()])
    assert (std.max(1) == 0).sum() == 4
    assert not any("board" in c["a"] + c["b"] for c in data["correlations"])


def test_flat_boards_fit_the_bent_ones_visibly_worse(noisy):
    _, _, on, off = noisy
    assert off.sigma0_px > 1.15 * on.sigma0_px
    assert len(off.outliers) > 10 * max(len(on.outliers), 1)


def test_exact_bent_block_recovers_the_flex_exactly():
    bb, camera, start = _block(0.0)
    result = adjust(bb.block.observations, start.reference, camera,
                    dataclasses.replace(SETTINGS, outlier_rejection=False), boards=start.rigid,
                    flex=bb.layout)
    assert result.sigma0_px < 1e-6
    est = flex.estimates(result.layout, result.state, result.cov)
    for name, truth in _truth(bb).items():
        got = [est[name][t]["value"] for t in flex.TERMS]
        assert np.abs(np.array(got) - truth).max() < 1e-8, name


def test_flex_jacobian_matches_finite_differences():
    bb, camera, start = _block(0.0)
    layout, state, _ = prepare(bb.block.observations, start.reference, camera, SETTINGS)
    layout, state = attach(layout, state, start.rigid)
    layout, state = flex.attach(layout, state, bb.layout)
    state = dataclasses.replace(state, flex=np.full_like(state.flex, 1e-3))  # off flat
    lin = linearise(layout, state)
    cols = flex.flex_columns(layout)
    first = 6 + len(layout.estimated) + 6 * len(layout.board_names)
    datum = layout.flex.names.index(start.datum)
    for j in (0, datum, len(layout.flex.names) - 1):
        for q in range(2):
            step = np.zeros(layout.n_reduced)
            h = 1e-7
            step[cols[j, q]] = h
            moved = state.updated(layout, step, np.zeros_like(state.points))
            assert moved.flex[j, q] == pytest.approx(1e-3 + h, abs=1e-15)
            plus = linearise(layout, moved)
            numeric = -(plus.residual_px - lin.residual_px) / h  # residual = observed - model
            analytic = lin.jr[:, :, first + 2 * j + q] * layout.sigma_px
            assert np.abs(analytic).max() > 0
            assert np.abs(numeric - analytic).max() < 1e-3 * max(np.abs(analytic).max(), 1.0)


def test_board_run_reports_the_flex_with_its_std():
    bb = board_block(np.random.default_rng(5), noise_px=0.1, flex_m=FLEX_M[:5], n_boards=5)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    out = adjust_on_boards(bb.block.observations, bb.layout, camera,
                           AdjustmentConfig(board_flex="paraboloid"))
    boards = out.results.to_json()["boards"]["boards"]
    for k, name in enumerate(bb.layout.names):
        bend = boards[name]["flex_m"]
        for i, term in enumerate(flex.TERMS):
            assert abs(bend[term]["value"] - FLEX_M[k, i]) < 3 * bend[term]["std"]
    assert "board flex k1, k2" in _summary(out.results)
    plain = adjust_on_boards(bb.block.observations, bb.layout, camera, AdjustmentConfig())
    assert not any("flex_m" in b for b in plain.results.to_json()["boards"]["boards"].values())
    assert "board flex" not in _summary(plain.results)


def test_sheets_with_uncoded_dots_bend_after_the_dots_are_named():
    from tests.board_blocks import split_coded

    bb = board_block(np.random.default_rng(7), noise_px=0.1, flex_m=FLEX_M)
    coded, unidentified, truth_ids = split_coded(bb.block.observations)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    out = adjust_on_boards(coded, bb.layout, camera, AdjustmentConfig(board_flex="paraboloid"),
                           unidentified)
    data = out.results.to_json()
    # Named through the flat first bundle: predicted from the flat layouts.
    obs, n_coded = out.observations, len(coded)
    truth = {(i, tuple(uv)): p for i, uv, p in zip(unidentified.images,
                                                   map(tuple, unidentified.uv_px), truth_ids)}
    named = list(zip(obs.images[n_coded:], map(tuple, obs.uv_px[n_coded:]), obs.ids[n_coded:]))
    assert not [p for i, uv, p in named if truth[(i, uv)] != p]  # no wrong id
    assert len(named) >= 0.98 * len(unidentified)
    assert 0.09 < data["sigma0_px"] < 0.11
    for k, name in enumerate(bb.layout.names):
        bend = data["boards"]["boards"][name]["flex_m"]
        for i, term in enumerate(flex.TERMS):
            assert abs(bend[term]["value"] - FLEX_M[k, i]) < 3 * bend[term]["std"], (name, term)


def test_eccentricity_on_bent_boards_keeps_the_flex_and_the_outlier_decisions():
    """targets.eccentricity auto on boards: the corrected adjustment
    (eccentricity.adjust_with_eccentricity with boards= and flex=) still has every board as a
    rigid body with its flex, starts from the converged bundle and keeps its outliers."""
    from pipeline.config import TargetsConfig

    bb = board_block(np.random.default_rng(5), noise_px=0.1, flex_m=FLEX_M[:5], n_boards=5)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    settings = AdjustmentConfig(board_flex="paraboloid")
    plain = adjust_on_boards(bb.block.observations, bb.layout, camera, settings)
    out = adjust_on_boards(bb.block.observations, bb.layout, camera, settings,
                           targets=TargetsConfig())
    data = out.results.to_json()
    assert data["eccentricity"]["rounds"] >= 1
    assert data["eccentricity"]["n"] > 0.9 * data["n_image_points"]
    assert out.result.layout.board_names == plain.result.layout.board_names
    assert out.result.layout.flex is not None
    boards = data["boards"]["boards"]
    for k, name in enumerate(bb.layout.names):
        for i, term in enumerate(flex.TERMS):
            bend = boards[name]["flex_m"][term]
            assert abs(bend["value"] - FLEX_M[k, i]) < 3 * bend["std"], (name, term)
    removed = {(o["image"], o["id"]) for o in plain.results.to_json()["outliers"]}
    assert removed <= {(o["image"], o["id"]) for o in data["outliers"]}
    # warm: a few iterations from the converged bundle (a cold start takes several times more)
    assert out.result.iterations < plain.result.iterations
