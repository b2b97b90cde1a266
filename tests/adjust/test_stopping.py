"""The iteration ends without confirming steps, and continued solves start as Gauss-Newton,
yet every solution is the one that iterating on to a tighter tolerance reaches."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import adjust, engine
from pipeline.config import AdjustmentConfig
from tests.blocks import hall_block, room_block

FAST = AdjustmentConfig(outlier_rejection=False)
TIGHT = dataclasses.replace(FAST, tolerance=1e-6)  # negligible: 1e-12 of vTPv


def camera_std(result):
    offset = 6 * len(result.images)
    return result._std()[offset:]


def assert_same_solution(result, reference, sigma0_rtol=1e-8, in_std=1e-3):
    """sigma0 to sigma0_rtol, the camera unknowns to in_std of their standard deviations."""
    assert result.sigma0_px == pytest.approx(reference.sigma0_px, rel=sigma0_rtol)
    est = result.layout.est_index
    diff = np.abs(result.state.params[0, est] - reference.state.params[0, est])
    assert (diff <= in_std * camera_std(reference)).all(), diff / camera_std(reference)


def test_default_stop_is_the_converged_solution():
    """The step that the linear model predicts to change vTPv by less than 1e-8 is not
    taken; taking it and many more (tolerance 1e-6) changes nothing reported."""
    block = room_block(np.random.default_rng(3), noise_px=0.1)
    result = adjust(block.observations, block.reference, block.camera, FAST)
    tight = adjust(block.observations, block.reference, block.camera, TIGHT)
    assert tight.iterations >= result.iterations
    assert_same_solution(result, tight, sigma0_rtol=1e-9)


def test_a_converged_start_takes_no_step():
    """From its own result (same unknowns), a block starts as Gauss-Newton, and the first
    step it would take is negligible: no iteration, the same solution."""
    block = room_block(np.random.default_rng(4), noise_px=0.1)
    first = adjust(block.observations, block.reference, block.camera, FAST)
    again = adjust(block.observations, block.reference, block.camera, FAST, initial=first)
    assert again.iterations == 0
    assert again.sigma0_px == pytest.approx(first.sigma0_px, rel=1e-12)
    np.testing.assert_allclose(again.state.params, first.state.params, rtol=0, atol=1e-12)


def test_a_changed_start_from_a_result_still_converges():
    """Observations moved by 0.05 px (an eccentricity correction's size) from a result: a
    Gauss-Newton step or two, and the solution of a cold start on the moved observations."""
    rng = np.random.default_rng(5)
    block = room_block(rng, noise_px=0.1)
    first = adjust(block.observations, block.reference, block.camera, FAST)
    moved = dataclasses.replace(block.observations, uv_px=block.observations.uv_px
                                + rng.normal(0, 0.05, block.observations.uv_px.shape))
    again = adjust(moved, block.reference, block.camera, FAST, initial=first)
    cold = adjust(moved, block.reference, block.camera, TIGHT)
    assert again.iterations <= 2
    assert_same_solution(again, cold)


def test_sampled_first_stage_gives_the_whole_block_solution(monkeypatch):
    """A block of 12,000 observations: the first stage (c, x0, y0, then everything) runs on
    a sample of its points; the whole block then needs at most 3 Gauss-Newton steps, and the
    solution is that of the stages on all points."""
    block = hall_block(np.random.default_rng(6), n_images=20, n_points=5000,
                       n_observations=12000)
    calls = []
    solve = engine.levenberg_marquardt

    def counted(layout, *args):
        state, lin, normals, info = solve(layout, *args)
        calls.append((len(layout.obs_image), info.iterations))
        return state, lin, normals, info

    monkeypatch.setattr(engine, "levenberg_marquardt", counted)
    sampled = adjust(block.observations, block.reference, block.camera, FAST)
    n_obs = len(sampled.layout.obs_image)
    assert [n < n_obs for n, _ in calls] == [True, True, False]  # two stages on the sample
    assert calls[-1][1] <= 3 and sampled.iterations == sum(i for _, i in calls)
    monkeypatch.setattr(engine, "STAGE_ONE_OBSERVATIONS", 10**9)  # no sample
    calls.clear()
    whole = adjust(block.observations, block.reference, block.camera, TIGHT)
    assert [n for n, _ in calls] == [n_obs, n_obs]
    assert_same_solution(sampled, whole)
