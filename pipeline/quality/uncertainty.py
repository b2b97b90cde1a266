"""Projection uncertainty: the std of the projection of the ray behind each pixel, first order.

At infinity (uncertainty.csv, docs/conventions.md): a ray v fixed in the camera frame,
projected with the adjusted camera parameters theta; cov(q) = J C_theta J^T with
J = dq/dtheta. With a distance d the point p = d v is tied to the object through the poses as
mrcal does ("mean-pcam"): it moves by dp = -t + p x r, t and r the mean pose increments kept in
results.json (pipeline/adjust/covariance_json.py), so J = [-dq/dp, dq/dp [p]x, dq/dtheta] over
(t, r, theta).
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import PARAM_INDEX, project_with_jacobians
from pipeline.errors import InputError
from pipeline.orient.geometry import skew
from pipeline.quality.grid import PixelGrid, default_field_deg, pixel_grid


@dataclass(frozen=True)
class ParameterCovariance:
    """A posteriori covariance over (t_x..t_z [m], r_x..r_z [rad], estimated parameters)."""

    names: tuple
    matrix: np.ndarray

    @property
    def camera(self):
        return self.matrix[6:, 6:]

    @property
    def index(self):
        return np.array([PARAM_INDEX[n] for n in self.names], dtype=int)


def read_covariance(entry, where="results.json"):
    """ParameterCovariance of results.json's `covariance` dict; InputError naming what is
    missing or malformed."""
    if not isinstance(entry, dict) or "matrix" not in entry or "parameters" not in entry:
        raise InputError(f"{where}: no 'covariance' (written by fisheye adjust and run since "
                         "projection uncertainty was added); rerun the adjustment")
    names = tuple(entry["parameters"])
    unknown = [n for n in names if n not in PARAM_INDEX]
    matrix = np.asarray(entry["matrix"], dtype=float)
    if unknown or matrix.shape != (6 + len(names),) * 2 or not np.isfinite(matrix).all():
        raise InputError(f"{where}: covariance.matrix must be a finite {(6 + len(names))}-square "
                         f"matrix over t, r and {', '.join(names)}")
    return ParameterCovariance(names, matrix)


def _to_px(jac_mm, pixel_size_mm):
    """Rows x', y' (mm, y up) -> u, v (px, v down)."""
    return jac_mm * (np.array([1.0, -1.0]) / pixel_size_mm)[:, None]


def projection_covariance(camera, covariance, rays, distance_m=None):
    """(M, 2, 2) covariance in px^2 of the projection of unit rays (M, 3) fixed in the camera
    frame, at infinity or at distance_m metres (see the module docstring)."""
    rays = np.asarray(rays, dtype=float)
    point = rays if distance_m is None else distance_m * rays
    _, _, dq_dparams, dq_dpoint = project_with_jacobians(camera.model, point, camera.params)
    j_theta = _to_px(dq_dparams[..., covariance.index], camera.pixel_size_mm)
    if distance_m is None:
        jac, cov = j_theta, covariance.camera
    else:
        j_point = _to_px(dq_dpoint, camera.pixel_size_mm)
        jac = np.concatenate([-j_point, j_point @ skew(point), j_theta], axis=-1)
        cov = covariance.matrix
    return jac @ cov @ np.swapaxes(jac, -1, -2)


def std_from_covariance(cov_q):
    """std_px = sqrt(trace), and (std_u, std_v) (M, 2), of (M, 2, 2) covariances."""
    diag = np.clip(np.einsum("...ii->...i", cov_q), 0.0, None)
    return np.sqrt(diag.sum(-1)), np.sqrt(diag)


@dataclass(frozen=True)
class UncertaintyMap:
    grid: PixelGrid
    std_px: np.ndarray       # (M,)
    std_uv_px: np.ndarray    # (M, 2)
    distance_m: float | None
    field_deg: float

    def rows(self):
        """uncertainty.csv rows: u, v, std_px, std_u_px, std_v_px."""
        return np.column_stack([self.grid.uv, self.std_px, self.std_uv_px])


def uncertainty_map(results, n=50, distance_m=None, max_incidence_deg=None,
                    where="results.json"):
    """The map of a pipeline.results.Results over an n x n grid inside the image circle
    (docs/uncertainty.md); max_incidence_deg defaults to the calibrated field plus a margin."""
    if distance_m is not None and not (np.isfinite(distance_m) and distance_m > 0):
        raise InputError(f"--distance {distance_m}: give a positive distance in metres")
    covariance = read_covariance(results.covariance, where)
    camera = results.camera_model()
    field = max_incidence_deg if max_incidence_deg is not None else \
        default_field_deg(camera.model, results.max_incidence_deg)
    grid = pixel_grid(camera, n, field)
    if not len(grid.uv):
        raise InputError(f"{where}: no pixel of the {n} x {n} grid maps to a ray within "
                         f"{field:g} deg; give a larger --max-incidence-deg or --grid, or "
                         "check the camera parameters")
    std, std_uv = std_from_covariance(projection_covariance(camera, covariance, grid.rays,
                                                            distance_m))
    return UncertaintyMap(grid, std, std_uv, distance_m, float(field))
