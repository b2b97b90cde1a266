"""The calibrator adapters on a small room block (four stations)."""

import cv2
import pytest
from threadpoolctl import threadpool_limits

from bench.peers import compare, opencv_fisheye, opencv_omnidir, ours, scipy_baseline
from bench.peers.accuracy import grid_error, held_out_error
from bench.peers.scenario import make_scenario


@pytest.fixture(scope="module")
def small():
    return make_scenario("equisolid 180", 3, n_stations=4)


def test_scipy_baseline_recovers_noise_free_truth():
    exact = make_scenario("equisolid 190", 4, noise_px=0.0, n_stations=4)
    fit = scipy_baseline.fit(exact, repeats=1)
    assert fit.ok and fit.rms_px < 1e-5
    assert grid_error(fit.project_rays, exact.truth, 94.0).max_px < 1e-3
    assert held_out_error(fit, exact).max_px < 1e-3


# The claims on this 4-station block (seed 3): ours and scipy recover the lens to ~0.03 px
# over the grid and ~0.02 px at held-out points; cv2.fisheye to ~0.035 px with held-out
# points twice as far off (per-view poses); cv2.omnidir keeps a third of the views and is
# ~0.7 px off. Bounds are ~1.5x the measured values, so a claim that breaks fails here.


def test_cv2_fisheye_fits_below_90_degrees(small):
    fit = opencv_fisheye.fit(small, repeats=1)
    assert fit.ok, fit.message
    assert fit.extra["max_incidence_deg"] < 90.0 and 0.07 < fit.rms_px < 0.13
    assert grid_error(fit.project_rays, small.truth, 85.0).rms_px < 0.05
    held = held_out_error(fit, small)
    assert held.n_points > 100 and held.n_failed == 0 and 0.035 < held.rms_px < 0.08


def test_cv2_omnidir_rejects_views_and_misses_the_lens(small):
    fit = opencv_omnidir.fit(small, repeats=1)
    assert fit.ok, fit.message
    used, total = map(int, fit.extra["views"].split("/"))
    assert used < total / 2 and 1.0 < fit.extra["xi"] < 2.5
    grid = grid_error(fit.project_rays, small.truth, 85.0)
    assert grid.n_failed == 0 and grid.rms_px > 0.3


def test_ours_adapter(small):
    fit = ours.fit(small, repeats=1)
    assert fit.ok, fit.message
    assert 0.08 < fit.extra["sigma0_px"] < 0.12
    assert grid_error(fit.project_rays, small.truth, 85.0).rms_px < 0.045
    held = held_out_error(fit, small)
    assert held.n_failed == 0 and held.rms_px < 0.03


def test_scipy_best_configuration_reaches_our_minimum(small):
    fit = scipy_baseline.fit(small, repeats=1)
    assert fit.ok, fit.message
    assert grid_error(fit.project_rays, small.truth, 85.0).rms_px < 0.045
    assert held_out_error(fit, small).rms_px < 0.03
    starts, _ = scipy_baseline.start_exteriors(small)
    default = scipy_baseline.solve_call(small, starts, best=False)()
    best = scipy_baseline.solve_call(small, starts)()
    assert abs(best.cost - default.cost) <= 1e-6 * default.cost


def test_tables_render_every_method(small):
    fit = scipy_baseline.fit(small, repeats=1)
    recs = [compare.evaluate(small, fit)]
    table = compare.accuracy_table(recs)
    assert "scipy least_squares" in table and "1/1" in table


@pytest.mark.slow
def test_accuracy_goals_hold_on_the_190_degree_lens():
    """The accuracy claims of docs/benchmarks.md (timings are not asserted: shared machine).

    Under the bench's conditions (bench/peers/single_thread.py: one OpenCV and one BLAS
    thread): with OpenCV's default threads, cv2.fisheye.calibrate at its default termination
    diverged on one seed (reprojection RMS 155 px at 89.5 deg), 2/3 instead of 3/3."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with threadpool_limits(limits=1):
            records = compare.run(scenarios=("equisolid 190",))
    finally:
        cv2.setNumThreads(threads)
    rows = {row[0]: row for row in compare.accuracy_rows(records, "equisolid 190")}
    assert all(row[1] == "3/3" for row in rows.values())
    goal = compare.goal_rows(records)[0]
    assert goal[1].endswith("yes") and goal[2].endswith("yes")  # grid and held-out vs OpenCV
    assert goal[6].endswith("yes") and goal[7].endswith("yes")  # covariance consistency
    fisheye = [r for r in records if r.fit.method == opencv_fisheye.METHOD]
    assert all(r.grid.n_failed > 0 and r.grid.max_ok_incidence_deg < 90 for r in fisheye)
