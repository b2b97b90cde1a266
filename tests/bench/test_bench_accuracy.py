"""The ray-grid metric: zero for the truth, sensitive to a 1-px principal point shift, and it
counts rays a lens cannot image as failures."""

import numpy as np
import pytest

from bench.peers import opencv_fisheye
from bench.peers.accuracy import (
    grid_error,
    grid_limit_deg,
    predicted_grid_rms,
    ray_grid,
    truth_lens,
)
from bench.peers.result import to_opencv_frame
from bench.peers.scenario import SENSOR, make_scenario
from pipeline.camera import Camera, incidence_angle, parameter_vector


@pytest.fixture(scope="module")
def truth():
    return make_scenario("equisolid 190", 0).truth


def test_grid_spans_the_requested_incidence():
    alpha = np.degrees(incidence_angle(ray_grid(94.0)))
    assert alpha.min() == pytest.approx(0.0) and alpha.max() == pytest.approx(94.0)
    assert np.allclose(np.linalg.norm(ray_grid(30.0), axis=-1), 1.0)
    assert grid_limit_deg(180.0) == 85.0 and grid_limit_deg(190.0) == 94.0


def test_truth_against_itself_is_zero(truth):
    err = grid_error(truth_lens(truth), truth, 94.0)
    assert err.rms_px < 1e-9 and err.max_px < 1e-9 and err.n_failed == 0


def test_one_pixel_principal_point_shift_is_detected(truth):
    params = truth.params.copy()
    params[1] += SENSOR[2]  # x0 + 1 px
    shifted = Camera(truth.model, *SENSOR, params)
    raw = grid_error(truth_lens(shifted), truth, 94.0, align=False)
    assert raw.rms_px == pytest.approx(1.0, abs=1e-9)
    # A rotation absorbs most of a shift near the axis, not over a 188-degree field.
    aligned = grid_error(truth_lens(shifted), truth, 94.0)
    assert 0.1 < aligned.rms_px < 0.9 and aligned.max_px > 0.5
    assert aligned.rotation_deg > 0.01


def test_a_pure_rotation_is_aligned_away(truth):
    from scipy.spatial.transform import Rotation

    turn = Rotation.from_rotvec([0.01, -0.02, 0.005])

    def rotated(rays):
        return truth_lens(truth)(turn.apply(rays))
    assert grid_error(rotated, truth, 94.0, align=False).rms_px > 10
    assert grid_error(rotated, truth, 94.0).rms_px < 1e-6


def test_rays_beyond_90_degrees_fail_for_cv2_fisheye():
    # Kannala-Brandt with D = 0 is the plain equidistant lens: exact below 90 degrees, so
    # this also checks our -> OpenCV frame conversion.
    c_mm = 7.2
    truth = Camera("equidistant", *SENSOR, parameter_vector(c=c_mm))
    f = c_mm / SENSOR[2]
    K = np.array([[f, 0, (SENSOR[0] - 1) / 2], [0, f, (SENSOR[1] - 1) / 2], [0, 0, 1.0]])
    lens = opencv_fisheye.lens(K, np.zeros((4, 1)))
    err = grid_error(lambda rays: lens(to_opencv_frame(rays)), truth, 94.0)
    alpha = np.degrees(incidence_angle(ray_grid(94.0)))
    assert err.n_failed == int((alpha >= 90.0).sum()) > 0
    assert err.max_ok_incidence_deg < 90.0 and err.max_px < 1e-6


def test_covariance_prediction_matches_monte_carlo(truth):
    # Draw lens errors from a covariance; the aligned grid RMS must average to the prediction.
    rng = np.random.default_rng(5)
    estimated = np.array([0, 1, 2, 3])  # c, x0, y0, A1
    std = np.array([2e-4, 3e-4, 3e-4, 2e-7])
    corr = np.array([[1, 0.3, 0, 0.5], [0.3, 1, 0, 0], [0, 0, 1, 0], [0.5, 0, 0, 1.0]])
    cov = corr * np.outer(std, std)
    predicted, dof = predicted_grid_rms(truth, estimated, cov, 94.0)
    squares = []
    for draw in rng.multivariate_normal(np.zeros(4), cov, size=40):
        params = truth.params.copy()
        params[estimated] += draw
        err = grid_error(truth_lens(Camera(truth.model, *SENSOR, params)), truth, 94.0)
        squares.append(err.rms_px**2)
    assert 1.0 <= dof <= 4.0
    assert np.sqrt(np.mean(squares)) == pytest.approx(predicted, rel=0.25)
