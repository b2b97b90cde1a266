"""A regular pixel grid inside the image circle, with the camera-frame ray behind each pixel."""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import get_projection, incidence_angle

FIELD_MARGIN_DEG = 10.0  # how far past the calibrated field a map extrapolates by default


@dataclass(frozen=True)
class PixelGrid:
    """u (n_u,), v (n_v,) pixel coordinates; inside (n_v, n_u) marks the kept nodes, whose
    pixels uv (M, 2), unit rays (M, 3) and incidence angles (M,) follow in row-major order."""

    u: np.ndarray
    v: np.ndarray
    inside: np.ndarray
    uv: np.ndarray
    rays: np.ndarray
    incidence_deg: np.ndarray

    def image(self, values, fill=np.nan):
        """(n_v, n_u) array of per-node values (M,), `fill` outside the image circle."""
        out = np.full(self.inside.shape, fill, dtype=float)
        out[self.inside] = values
        return out


def default_field_deg(model, calibrated_deg):
    """The calibrated field plus FIELD_MARGIN_DEG, within what the model can image."""
    projection = get_projection(model)
    limit = np.degrees(projection.max_incidence_rad) - (0.0 if projection.max_inclusive
                                                        else 0.5)
    if calibrated_deg is None:
        return float(limit)
    return float(min(calibrated_deg + FIELD_MARGIN_DEG, limit))


def pixel_grid(camera, n=50, max_incidence_deg=180.0):
    """n x n nodes over the sensor (corner pixel centres included) whose ray the camera
    unprojects, maps back onto the same pixel, and sees within max_incidence_deg."""
    u = np.linspace(0.0, camera.width_px - 1.0, n)
    v = np.linspace(0.0, camera.height_px - 1.0, n)
    uv = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 2)
    rays, valid = camera.unproject_px(uv)
    back, seen = camera.project_px(rays)
    alpha = np.degrees(incidence_angle(rays))
    keep = (valid & seen & (np.linalg.norm(back - uv, axis=-1) < 1e-3)
            & (alpha <= max_incidence_deg))
    return PixelGrid(u, v, keep.reshape(n, n), uv[keep], rays[keep], alpha[keep])
