"""Rotations, angle units and the pixel <-> image mm conversion of docs/conventions.md, Frames."""

import numpy as np
import pytest

from pipeline.camera import (
    angles_from_matrix,
    gon_to_rad,
    image_mm_to_pixel,
    pixel_to_image_mm,
    rad_to_gon,
    rotation_matrix,
)
from pipeline.camera.frames import rotation_matrix_derivatives


def test_omega_200_gon_looks_up():
    r = rotation_matrix(gon_to_rad([200.0, 0.0, 0.0]))
    np.testing.assert_allclose(r @ [0, 0, -1], [0, 0, 1], atol=1e-15)  # viewing direction
    np.testing.assert_allclose(r @ [1, 0, 0], [1, 0, 0], atol=1e-15)   # image x stays world X


def test_elementary_rotations_are_right_handed():
    quarter = np.pi / 2
    np.testing.assert_allclose(rotation_matrix([quarter, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(rotation_matrix([0, quarter, 0]) @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rotation_matrix([0, 0, quarter]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_matrix_is_omega_phi_kappa_product():
    o, p, k = 0.3, -0.4, 1.1
    expected = rotation_matrix([o, 0, 0]) @ rotation_matrix([0, p, 0]) @ rotation_matrix([0, 0, k])
    np.testing.assert_allclose(rotation_matrix([o, p, k]), expected, atol=1e-15)


def test_angles_round_trip_over_random_attitudes():
    rng = np.random.default_rng(7)
    angles = rng.uniform([-np.pi, -np.pi / 2 + 1e-3, -np.pi], [np.pi, np.pi / 2 - 1e-3, np.pi],
                         (500, 3))
    r = rotation_matrix(angles)
    np.testing.assert_allclose(angles_from_matrix(r), angles, atol=1e-9)
    assert np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=1e-14)


@pytest.mark.parametrize("phi_gon", [100.0, -100.0, 100.0 - 1e-9, -100.0 + 1e-7])
def test_gimbal_lock_gives_finite_angles_that_reproduce_the_matrix(phi_gon):
    r = rotation_matrix(gon_to_rad([37.0, phi_gon, 12.0]))
    angles = angles_from_matrix(r)
    assert np.isfinite(angles).all()
    np.testing.assert_allclose(rotation_matrix(angles), r, atol=1e-7)


def test_rotation_derivatives_match_finite_differences():
    angles = np.array([0.4, -0.7, 2.2])
    analytic = rotation_matrix_derivatives(angles)
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-6
        numeric = (rotation_matrix(angles + step) - rotation_matrix(angles - step)) / 2e-6
        np.testing.assert_allclose(analytic[k], numeric, atol=1e-9)


def test_gon_radians():
    assert rad_to_gon(np.pi) == pytest.approx(200.0)
    assert gon_to_rad(400.0) == pytest.approx(2 * np.pi)


def test_pixel_mm_conversion():
    w, h, p = 4500, 3000, 0.008
    np.testing.assert_allclose(pixel_to_image_mm([2249.5, 1499.5], w, h, p), [0, 0])
    np.testing.assert_allclose(pixel_to_image_mm([0.0, 0.0], w, h, p), [-17.996, 11.996])
    uv = np.random.default_rng(1).uniform(0, 4000, (10, 2))
    np.testing.assert_allclose(image_mm_to_pixel(pixel_to_image_mm(uv, w, h, p), w, h, p), uv)
