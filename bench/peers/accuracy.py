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

from pipeline.camera import project_with_jacobians


def ray_grid(max_incidence_deg, n_rings=35, n_azimuths=36):
    """Unit rays (N, 3) in our camera frame (looking along -z), incidence 0..max."""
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


def predicted_grid_rms(camera, estimated, covariance, max_incidence_deg):
    """(RMS, dof): the grid RMS distance that a parameter covariance predicts after the best
    rotation, and the effective degrees of freedom of its square (Satterthwaite).

    camera: the fitted pipeline.camera.Camera; estimated: indices (k,) into PARAM_NAMES of the
    estimated parameters; covariance: their (k, k) covariance in our units. Linearised: the
    pixel Jacobian of the grid with respect to the parameters, less its projection on the
    three rotation directions (the alignment absorbs those), propagated:
    sqrt(trace(E C E^T) / n_rays). The squared grid RMS of one fit is then a weighted sum of
    chi-square variables with weights the eigenvalues l of E C E^T; dof = (sum l)^2 / sum l^2.
    """
    rays = ray_grid(max_incidence_deg)
    _, ok, dq_dparams, dq_dpoint = project_with_jacobians(camera.model, rays, camera.params)
    rays, to_px = rays[ok], np.array([1.0, -1.0])[:, None] / camera.pixel_size_mm
    j_p = (to_px * dq_dparams[ok][..., estimated]).reshape(-1, len(estimated))
    # A small rotation turns a ray r into r + theta x r: d(ray)/d(theta) = -[r]x.
    cross = np.zeros((len(rays), 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -rays[:, 2], rays[:, 1], -rays[:, 0]
    cross -= np.swapaxes(cross, 1, 2)
    j_r = (to_px * (dq_dpoint[ok] @ -cross)).reshape(-1, 3)
    q, _ = np.linalg.qr(j_r)
    e = j_p - q @ (q.T @ j_p)
    weights = np.clip(np.linalg.eigvals((e.T @ e) @ covariance).real, 0.0, None)
    rms = float(np.sqrt(weights.sum() / len(rays)))
    return rms, float(weights.sum() ** 2 / max((weights**2).sum(), 1e-300))


def truth_lens(camera):
    """project_rays of a pipeline.camera.Camera (model validity only, not the sensor edge)."""
    def project_rays(rays):
        xy, ok = camera.project_mm(rays)
        return camera.mm_to_px(xy), ok
    return project_rays
