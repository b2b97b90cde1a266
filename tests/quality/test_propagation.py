"""First-order propagation against sampling, for every model and past 90 degrees: parameters
(and mean pose increments) drawn from a small covariance move the projection as predicted."""

import numpy as np
import pytest

from pipeline.camera import MODEL_NAMES, Camera, parameter_vector, project
from pipeline.camera.additional import PARAM_NAMES
from pipeline.orient.geometry import rotation_from_vector
from pipeline.quality.grid import pixel_grid
from pipeline.quality.uncertainty import ParameterCovariance, projection_covariance

FIELD = {"perspective": 60.0, "orthographic": 85.0}  # else 95 deg: past 180-degree fields


def _camera(model):
    c = {"perspective": 3.0, "orthographic": 5.0}.get(model, 4.0)
    return Camera(model, 1200, 1000, 0.01, parameter_vector(
        c=c, x0=0.02, y0=-0.01, A1=2e-4, A2=-1e-6, B1=1e-5, B2=-2e-5, C1=1e-4, C2=-5e-5))


def _covariance(rng, scale):
    k = 6 + len(PARAM_NAMES)
    a = rng.normal(size=(k, k)) * np.r_[[1e-3] * 3, [1e-4] * 3, 1e-4, 1e-4, 1e-4, 1e-6, 1e-8,
                                        1e-10, 1e-6, 1e-6, 1e-5, 1e-5][:, None]
    return ParameterCovariance(PARAM_NAMES, scale * a @ a.T / k)


@pytest.mark.parametrize("model", MODEL_NAMES)
@pytest.mark.parametrize("distance_m", [None, 2.0])
def test_sampled_spread_matches_first_order(model, distance_m):
    rng = np.random.default_rng(3)
    camera = _camera(model)
    grid = pixel_grid(camera, 9, FIELD.get(model, 95.0))
    assert len(grid.rays) > 20
    cov = _covariance(rng, 1.0)
    predicted = projection_covariance(camera, cov, grid.rays, distance_m)
    draws = rng.multivariate_normal(np.zeros(len(cov.matrix)), cov.matrix, size=4000)
    params = np.tile(camera.params, (len(draws), 1))
    params[:, cov.index] += draws[:, 6:]
    if distance_m is None:
        points = np.broadcast_to(grid.rays, (len(draws),) + grid.rays.shape)
    else:  # p' = R(e)^T (p - t): the mean pose increments of covariance_json
        points = (distance_m * grid.rays - draws[:, None, :3]) @ rotation_from_vector(
            draws[:, 3:6])
    q = camera.mm_to_px(project(model, points, params[:, None, :])[0])
    spread = q.var(axis=0, ddof=1).sum(-1)
    ratio = np.sqrt(spread / np.einsum("mii->m", predicted))
    assert np.all(np.abs(ratio - 1) < 0.06), ratio.min()
