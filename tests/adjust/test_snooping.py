"""Baarda's data snooping finds injected gross errors and leaves good observations alone."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig
from pipeline.io import Observations
from tests.blocks import TRUTH_PARAMS, room_block


def with_gross_errors(block, rng, count, low, high):
    obs = block.observations
    rows = rng.choice(len(obs), count, replace=False)
    uv = obs.uv_px.copy()
    angle = rng.uniform(0, 2 * np.pi, count)
    uv[rows] += rng.uniform(low, high, count)[:, None] * np.stack([np.cos(angle),
                                                                   np.sin(angle)], 1)
    bad = {(obs.images[i], obs.ids[i]) for i in rows}
    return Observations(obs.images, obs.ids, uv, obs.sigma_px, {}), bad


def test_finds_five_gross_errors_without_false_removal():
    """~1,000 image points (1,700 coordinates), 5 gross errors of 3-20 px. The a priori sigma
    (0.1 px) is set a little above the noise (0.07 px) as in practice: at 3.29 with the exact
    sigma about alpha0 = 0.1 % of all good coordinates would be flagged (see the next test)."""
    rng = np.random.default_rng(21)
    block = room_block(rng, noise_px=0.07, n_points=160)
    obs, bad = with_gross_errors(block, rng, 5, 3.0, 20.0)
    result = adjust(obs, block.reference, block.camera, AdjustmentConfig(sigma_px=0.1))
    assert set(result.removed) == bad
    assert all(o["normalized_residual"] > 3.29 for o in result.outliers)
    assert not result.used[[i for i, k in enumerate(zip(obs.images, obs.ids)) if k in bad]].any()
    assert result.used.sum() == len(obs) - 5
    assert np.array_equal(np.flatnonzero(result.used), result.used_rows)
    assert len(result.residuals_px) == len(result.used_rows) == len(result.normalized_residuals)
    assert result.normalized_residuals.max() < 3.29
    np.testing.assert_allclose(result.camera_params("img00")[0], TRUTH_PARAMS[0], atol=1e-3)
    out = result.to_json()
    assert {(o["image"], o["id"]) for o in out["outliers"]} == bad


def test_false_alarm_rate_is_about_alpha0():
    rng = np.random.default_rng(5)
    block = room_block(rng, noise_px=0.1)
    result = adjust(block.observations, block.reference, block.camera, AdjustmentConfig())
    coordinates = 2 * len(block.observations)
    assert len(result.outliers) <= 0.004 * coordinates  # expected 0.1 %, a few at most
    assert 0.9 < result.sigma0_px / 0.1 < 1.1


def test_snooping_rounds_limit_is_reported():
    rng = np.random.default_rng(21)
    block = room_block(rng, noise_px=0.07, n_points=160)
    obs, bad = with_gross_errors(block, rng, 5, 3.0, 20.0)
    settings = AdjustmentConfig(sigma_px=0.1, snooping_rounds=1)
    result = adjust(obs, block.reference, block.camera, settings)
    assert 0 < len(result.outliers) < 5
    assert any("snooping_rounds" in w for w in result.warnings)


def test_rounds_continue_from_the_last_solution():
    """Each round re-solves from the last state and damping (a Gauss-Newton step or so per
    round, not a cold start), and ends at the solution of the observations it kept."""
    rng = np.random.default_rng(21)
    block = room_block(rng, noise_px=0.07, n_points=160)
    obs, bad = with_gross_errors(block, rng, 5, 3.0, 20.0)
    settings = AdjustmentConfig(sigma_px=0.1)
    result = adjust(obs, block.reference, block.camera, settings)
    plain = dataclasses.replace(settings, outlier_rejection=False)
    kept = adjust(obs.subset(result.used), block.reference, block.camera, plain)
    assert set(result.removed) == bad
    assert result.iterations <= kept.iterations + len(result.outliers)
    assert result.sigma0_px == pytest.approx(kept.sigma0_px, rel=1e-7)
    std = result._std()[6 * len(result.images):]
    est = result.layout.est_index
    diff = np.abs(result.state.params[0, est] - kept.state.params[0, est])
    assert (diff < 1e-2 * std).all()
