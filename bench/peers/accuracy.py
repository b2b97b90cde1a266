"""Accuracy against truth, the same for every method.

Ray grid: camera-frame rays from 0 to 85 degrees (94 for the 190-degree lens) on rings of
azimuths, projected through the truth and through the fitted lens after the rotation that
best aligns the fitted camera frame with the truth frame (least squares over the grid; a
lens calibration fixes the lens, not the camera frame's attitude, and every method gets the
same benefit). Reported: RMS and max of the pixel distance |uv_fit - uv_truth| and the rays the
fitted lens cannot image at all (failures).

Held-out points: the exact projections of points no fit saw, against each method's
prediction with its own poses.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation


def ray_grid(max_incidence_deg, n_rings=35, n_azimuths=36):
    """Unit rays (N, 3) in the SPEC camera frame (looking along -z), incidence 0..max."""
    alpha = np.radians(np.linspace(0.0, max_incidence_deg, n_rings))
    beta = np.radians(np.arange(n_azimuths) * 360.0 / n_azimuths)
    a, b = (g.ravel() for g in np.meshgrid(alpha, beta, indexing="ij"))
    return np.stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), -np.cos(a)], axis=-1)


def grid_limit_deg(fov_deg):
    """85 degrees for a 180-degree lens; up to 1 degree inside the field otherwise."""
    return 85.0 if fov_deg <= 180.0 else fov_deg / 2 - 1.0


@dataclass(frozen=True)
class GridError:
    rms_px: float
    max_px: float
    n_rays: int
    n_failed: int          # rays the fitted lens cannot image
    rotation_deg: float    # size of the aligning rotation
    max_ok_incidence_deg: float  # largest incidence the fitted lens images


MAX_ALIGN_DEG = 10.0    # a frame misalignment, not a different camera: fits agree to < 0.1 deg
OUT_OF_RANGE_PX = 1e4


def align_rotation(project_fit, rays, uv_truth):
    """Rotation vector theta (each component within MAX_ALIGN_DEG) minimising
    sum |project_fit(R(theta) ray) - uv_truth|^2 over the rays the fit images at theta = 0."""
    _, ok = project_fit(rays)
    if ok.sum() < 3:
        return np.zeros(3)

    def residuals(theta):
        uv, still = project_fit(Rotation.from_rotvec(theta).apply(rays[ok]))
        # A ray turned out of the lens's range costs a constant: no pull, but no gain either.
        return np.where(still[:, None], uv - uv_truth[ok], OUT_OF_RANGE_PX).ravel()
    bound = np.radians(MAX_ALIGN_DEG)
    return least_squares(residuals, np.zeros(3), bounds=(-bound, bound), x_scale=1e-3,
                         xtol=1e-14, ftol=1e-14).x


def grid_error(project_fit, truth, max_incidence_deg, align=True):
    """GridError of a fitted lens project_fit(rays) -> (uv, valid) against Camera `truth`."""
    rays = ray_grid(max_incidence_deg)
    xy, truth_ok = truth.project_mm(rays)
    uv_truth = truth.mm_to_px(xy)
    rays, uv_truth = rays[truth_ok], uv_truth[truth_ok]
    theta = align_rotation(project_fit, rays, uv_truth) if align else np.zeros(3)
    uv, ok = project_fit(Rotation.from_rotvec(theta).apply(rays))
    dist = np.linalg.norm(uv - uv_truth, axis=-1)[ok]
    alpha = np.degrees(np.arccos(np.clip(-rays[:, 2], -1, 1)))
    return GridError(
        rms_px=float(np.sqrt(np.mean(dist**2))) if dist.size else float("nan"),
        max_px=float(dist.max()) if dist.size else float("nan"),
        n_rays=len(rays), n_failed=int((~ok).sum()),
        rotation_deg=float(np.degrees(np.linalg.norm(theta))),
        max_ok_incidence_deg=float(alpha[ok].max()) if ok.any() else float("nan"))


@dataclass(frozen=True)
class HeldOutError:
    rms_px: float
    max_px: float
    n_points: int
    n_failed: int          # held-out observations the method could not predict


def held_out_error(fit, scenario):
    """Distance between each held-out prediction and the exact truth projection."""
    n = len(scenario.held_image)
    if fit.project_held is None or n == 0:
        return HeldOutError(float("nan"), float("nan"), n, n)
    uv, ok = fit.project_held()
    dist = np.linalg.norm(uv - scenario.held_uv, axis=-1)[ok]
    return HeldOutError(float(np.sqrt(np.mean(dist**2))) if dist.size else float("nan"),
                        float(dist.max()) if dist.size else float("nan"), n, int((~ok).sum()))


def truth_lens(camera):
    """project_rays of a pipeline.camera.Camera (model validity only, not the sensor edge)."""
    def project_rays(rays):
        xy, ok = camera.project_mm(rays)
        return camera.mm_to_px(xy), ok
    return project_rays
