"""The five projections with additional parameters: values, round trips, Jacobians, masks."""

import numpy as np
import pytest

from pipeline.camera import (
    MODEL_NAMES,
    PAPER_LENS,
    Camera,
    get_projection,
    incidence_angle,
    parameter_vector,
    project,
    project_object,
    project_object_with_jacobians,
    project_with_jacobians,
    rotation_matrix,
    unproject,
)

# Realistic additional parameters (paper Table 2 radial terms, small B and C) at c = 8 mm.
PARAMS = parameter_vector(PAPER_LENS, B1=2.0e-5, B2=-1.5e-5, C1=1.0e-4, C2=-5.0e-5)
MAX_DEG = {"perspective": 89.0, "orthographic": 89.0, "equidistant": 179.0,
           "equisolid": 179.0, "stereographic": 179.0}


def params_for(model):
    """PARAMS with A1..A3 rescaled so the radial correction at the model's largest radius is
    what the paper's lens has at its 16 mm image circle (a few percent): realistic magnitudes."""
    r_max = get_projection(model).radius(np.radians(MAX_DEG[model]), PARAMS[0])
    scaled = PARAMS.copy()
    for k in (1, 2, 3):
        scaled[2 + k] *= (16.0 / r_max) ** (2 * k)
    scaled[6:8] *= 16.0 / r_max
    return scaled


def ray(alpha_deg, azimuth_deg=0.0, distance=1.0):
    a, z = np.radians(alpha_deg), np.radians(azimuth_deg)
    a, z = np.broadcast_arrays(a, z)
    return distance * np.stack([np.sin(a) * np.cos(z), np.sin(a) * np.sin(z), -np.cos(a)], -1)


@pytest.mark.parametrize("model, alpha_deg, radius_mm", [
    ("equisolid", 60.0, 8.0),                      # 2 c sin 30 deg
    ("equidistant", 90.0, 8.0 * np.pi / 2),
    ("stereographic", 90.0, 16.0),                 # 2 c tan 45 deg
    ("orthographic", 30.0, 4.0),                   # c sin 30 deg
    ("perspective", 45.0, 8.0),                    # c tan 45 deg
    ("equidistant", 120.0, 8.0 * 2 * np.pi / 3),   # beyond 90 degrees
    ("equisolid", 179.0, 2 * 8.0 * np.sin(np.radians(179.0) / 2)),
])
def test_hand_computed_radius(model, alpha_deg, radius_mm):
    xy, valid = project(model, ray(alpha_deg, 30.0, 3.7), parameter_vector(c=8.0))
    assert valid
    assert np.hypot(*xy) == pytest.approx(radius_mm, rel=1e-12)
    assert np.degrees(np.arctan2(xy[1], xy[0])) == pytest.approx(30.0)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_on_axis_point_images_at_principal_point(model):
    PARAMS = params_for(model)
    xy, valid = project(model, np.array([0.0, 0.0, -2.0]), PARAMS)
    assert valid
    np.testing.assert_allclose(xy, PARAMS[1:3], atol=1e-15)
    rays, ok = unproject(model, PARAMS[1:3], PARAMS)
    assert ok
    np.testing.assert_allclose(rays, [0, 0, -1], atol=1e-12)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_round_trip_over_the_valid_field(model):
    PARAMS = params_for(model)
    alpha, azimuth = np.meshgrid(np.linspace(0, MAX_DEG[model], 90), np.arange(0, 360, 15))
    points = ray(alpha, azimuth, 2.5)
    xy, valid = project(model, points, PARAMS)
    assert valid.all()
    rays, ok = unproject(model, xy, PARAMS)
    assert ok.all()
    back, _ = project(model, rays, PARAMS)
    assert np.abs(back - xy).max() < 1e-9
    np.testing.assert_allclose(rays, points / 2.5, atol=1e-9)


def test_190_degree_lens_sees_behind_the_sensor_plane():
    points = ray(95.0, np.arange(0, 360, 45))
    for model in ("equidistant", "equisolid", "stereographic"):
        xy, valid = project(model, points, PARAMS)
        assert valid.all()
        assert np.degrees(incidence_angle(unproject(model, xy, PARAMS)[0])) == pytest.approx(95.0)


@pytest.mark.parametrize("model, alpha_deg", [
    ("perspective", 90.0), ("perspective", 120.0), ("orthographic", 91.0),
    ("equidistant", 180.0), ("equisolid", 180.0), ("stereographic", 180.0),
])
def test_points_outside_the_valid_range_are_flagged(model, alpha_deg):
    xy, valid = project(model, ray(alpha_deg), PARAMS)
    assert not valid
    assert np.isfinite(xy).all()


def test_projection_centre_is_flagged():
    _, valid = project("equisolid", np.zeros(3), PARAMS)
    assert not valid


def test_unreachable_radius_is_flagged():
    xy = np.array([[20.0, 0.0], [1.0, 0.0]])
    rays, valid = unproject("equisolid", xy, parameter_vector(c=8.0))
    assert valid.tolist() == [False, True]


def test_unknown_model_lists_valid_names():
    with pytest.raises(KeyError, match="equisolid"):
        get_projection("fishy")


def _numeric(f, x, eps):
    cols = []
    for k in range(x.shape[-1]):
        d = np.zeros_like(x)
        d[..., k] = eps[k] if np.ndim(eps) else eps
        # Five-point central difference: O(h^4), so the check is not limited by truncation.
        diff = -f(x + 2 * d) + 8 * f(x + d) - 8 * f(x - d) + f(x - 2 * d)
        cols.append(diff / (12 * d[..., k][..., None]))
    return np.stack(cols, axis=-1)


def _assert_close_jacobian(analytic, numeric):
    scale = np.maximum(np.abs(numeric), 1e-3 * np.abs(numeric).max())
    assert (np.abs(analytic - numeric) / scale).max() < 1e-6


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_camera_jacobians_match_central_differences(model):
    PARAMS = params_for(model)
    alpha, azimuth = np.meshgrid(np.r_[0.0, 1e-5, np.linspace(2, MAX_DEG[model] - 1, 12)],
                                 np.arange(5, 360, 40))
    points = ray(alpha, azimuth, 2.0) + np.array([0.0, 0.0, 0.0])
    _, _, dq_dparams, dq_dpoint = project_with_jacobians(model, points, PARAMS)
    num_point = _numeric(lambda p: project(model, p, PARAMS)[0], points, 1e-4)
    _assert_close_jacobian(dq_dpoint, num_point)
    steps = np.maximum(np.abs(PARAMS), 1e-12) * 1e-3
    params = np.broadcast_to(PARAMS, points.shape[:-1] + (10,)).copy()
    num_params = _numeric(lambda p: project(model, points, p)[0], params, steps)
    _assert_close_jacobian(dq_dparams, num_params)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_collinearity_jacobians_match_central_differences(model):
    PARAMS = params_for(model)
    rng = np.random.default_rng(3)
    exterior = np.array([0.3, -0.2, 1.4, np.pi - 0.2, 0.15, 0.7])
    directions = ray(rng.uniform(0, MAX_DEG[model] - 5, 40), rng.uniform(0, 360, 40))
    distance = rng.uniform(1, 3, (40, 1))
    points = exterior[:3] + distance * (directions @ rotation_matrix(exterior[3:]).T)
    _, valid, _, dq_dext, dq_dpoint = project_object_with_jacobians(model, points, exterior,
                                                                     PARAMS)
    assert valid.all()
    ext = np.broadcast_to(exterior, (40, 6)).copy()
    num_ext = _numeric(lambda e: project_object(model, points, e, PARAMS)[0], ext, 1e-4)
    _assert_close_jacobian(dq_dext, num_ext)
    num_pt = _numeric(lambda p: project_object(model, p, exterior, PARAMS)[0], points, 1e-4)
    _assert_close_jacobian(dq_dpoint, num_pt)


def test_broadcasting_shapes():
    points = ray(np.linspace(0, 80, 7), 10.0)[:, None, :] * np.ones((7, 4, 1))
    params = np.broadcast_to(PARAMS, (4, 10))
    xy, valid, dqp, dqx = project_with_jacobians("equisolid", points, params)
    assert xy.shape == (7, 4, 2) and valid.shape == (7, 4)
    assert dqp.shape == (7, 4, 2, 10) and dqx.shape == (7, 4, 2, 3)
    rays, ok = unproject("equisolid", xy, params)
    assert rays.shape == (7, 4, 3) and ok.shape == (7, 4)


def test_pixel_frame_of_camera():
    cam = Camera.from_parameters("equisolid", 4500, 3000, 0.008, {"c": PAPER_LENS["c"]})
    uv, valid = cam.project_px(np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(uv, [2249.5, 1499.5])
    # A point up and to the right in the camera frame (x, y > 0) images right and up (v smaller).
    uv, _ = cam.project_px(ray(10.0, 45.0))
    assert uv[0] > 2249.5 and uv[1] < 1499.5
    _, valid = cam.project_px(ray(89.0, 0.0))  # r = 11.2 mm > half width 18 mm? no: on sensor
    assert valid
    _, valid = cam.project_px(ray(89.0, 90.0))  # 11.2 mm above centre, half height is 12 mm
    assert valid
    _, valid = cam.project_px(ray(100.0, 90.0))
    assert not valid
