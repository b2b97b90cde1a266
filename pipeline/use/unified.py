"""Double sphere (Usenko et al. 2018) and EUCM (Khomutenko et al. 2016) cameras, as Basalt and
Kalibr (`ds`, `eucm`) define them, fitted to ours like the OpenCV exports (pipeline.use.export):
least squares on the pixels of a ray grid over the calibrated field, with its RMS and max.

Both see a ray through its full 3-D direction, not x/z, so they hold past 180 degrees where
their validity condition z > -w d allows (checked on every fitted ray). OpenCV frame:
(x, y, z)_opencv = (x, -y, -z) of ours (docs/conventions.md); pixels as OpenCV's.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pipeline.use.export import ExportRefused, _start, fit_rays, to_opencv_frame

PARAM_NAMES = {"ds": ("xi", "alpha"), "eucm": ("alpha", "beta")}  # Kalibr order, then fu..pv
START = {"ds": (0.0, 0.55), "eucm": (0.6, 1.0)}


def _w(alpha):
    return np.where(alpha <= 0.5, alpha / (1 - alpha), (1 - alpha) / alpha)


def project_unified(model, points_cv, extra, k):
    """Pixels (..., 2) and validity of OpenCV-frame points; extra = (xi, alpha) or (alpha,
    beta), k = (fu, fv, pu, pv)."""
    p = np.asarray(points_cv, float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if model == "ds":
        xi, alpha = extra
        d1 = np.sqrt(x * x + y * y + z * z)
        zs = xi * d1 + z
        d2 = np.sqrt(x * x + y * y + zs * zs)
        den = alpha * d2 + (1 - alpha) * zs
        w1 = _w(alpha)
        w2 = (w1 + xi) / np.sqrt(2 * w1 * xi + xi * xi + 1)
        valid = z > -w2 * d1
    else:
        alpha, beta = extra
        d = np.sqrt(beta * (x * x + y * y) + z * z)
        den = alpha * d + (1 - alpha) * z
        valid = z > -_w(alpha) * d if alpha > 0.5 else den > 0
    safe = np.where(np.abs(den) > 1e-12, den, 1e-12)
    uv = np.stack([k[0] * x / safe + k[2], k[1] * y / safe + k[3]], axis=-1)
    return uv, valid & (den > 0)


def unproject_unified(model, uv_px, extra, k):
    """OpenCV-frame unit rays (..., 3) of pixels, and where the model defines them."""
    uv = np.asarray(uv_px, float)
    mx, my = (uv[..., 0] - k[2]) / k[0], (uv[..., 1] - k[3]) / k[1]
    r2 = mx * mx + my * my
    if model == "ds":
        xi, alpha = extra
        arg = 1 - (2 * alpha - 1) * r2
    else:
        alpha, beta = extra
        arg = 1 - (2 * alpha - 1) * beta * r2
        xi = None
    ok = arg >= 0
    root = np.sqrt(np.clip(arg, 0, None))
    if model == "ds":
        mz = (1 - alpha * alpha * r2) / (alpha * root + 1 - alpha)
        disc = mz * mz + (1 - xi * xi) * r2
        ok &= disc >= 0
        scale = (mz * xi + np.sqrt(np.clip(disc, 0, None))) / (mz * mz + r2)
        ray = np.stack([scale * mx, scale * my, scale * mz - xi], axis=-1)
    else:
        mz = (1 - beta * alpha * alpha * r2) / (alpha * root + 1 - alpha)
        ray = np.stack([mx, my, mz], axis=-1)
    ray = ray / np.linalg.norm(ray, axis=-1, keepdims=True)
    return ray, ok


@dataclass(frozen=True)
class UnifiedCamera:
    """A fitted or read-back ds / eucm camera in the pipeline.quality.diff interface."""

    model: str
    width_px: int
    height_px: int
    extra: tuple      # (xi, alpha) or (alpha, beta)
    k: tuple          # (fu, fv, pu, pv)
    max_incidence_deg: float | None = None
    fit_rms_px: float | None = None
    fit_max_px: float | None = None
    n_rays: int = 0

    @property
    def intrinsics(self):
        """Kalibr's intrinsics vector: [xi alpha fu fv pu pv] or [alpha beta fu fv pu pv]."""
        return [float(v) for v in (*self.extra, *self.k)]

    def project_px(self, points_cam):
        uv, ok = project_unified(self.model, to_opencv_frame(points_cam), self.extra, self.k)
        on = ((uv[..., 0] >= -0.5) & (uv[..., 0] <= self.width_px - 0.5)
              & (uv[..., 1] >= -0.5) & (uv[..., 1] <= self.height_px - 0.5))
        return uv, ok & on

    def unproject_px(self, uv_px):
        rays, ok = unproject_unified(self.model, uv_px, self.extra, self.k)
        rays = to_opencv_frame(rays)  # the flip is its own inverse
        back, seen = self.project_px(rays)
        return rays, ok & seen & (np.linalg.norm(back - uv_px, axis=-1) < 1e-6)


def fit_unified(camera, model, field_deg, samples=161):
    """Least-squares fit of `model` ("ds" or "eucm") to `camera` over the rays of a
    samples x samples pixel grid up to field_deg incidence."""
    points, uv = fit_rays(camera, field_deg, samples)
    f, cx, cy = _start(camera)
    scale = 1.0 + START[model][1 if model == "ds" else 0]  # r = f (1 + alpha) tan-ish near axis
    x0 = np.r_[START[model], f * scale, f * scale, cx, cy]

    def residual(x):
        q, ok = project_unified(model, points, x[:2], x[2:])
        return np.where(ok[:, None], q - uv, 1e3).ravel()

    x = least_squares(residual, x0, method="lm", x_scale="jac", max_nfev=4000).x
    q, ok = project_unified(model, points, x[:2], x[2:])
    if not ok.all():
        raise ExportRefused(f"the fitted {model} model is not valid for {int((~ok).sum())} of "
                            f"the rays up to {field_deg:.1f} deg; choose a smaller "
                            "--max-incidence-deg")
    error = np.linalg.norm(q - uv, axis=-1)
    return UnifiedCamera(model, camera.width_px, camera.height_px, tuple(map(float, x[:2])),
                         tuple(map(float, x[2:])), float(field_deg),
                         float(np.sqrt(np.mean(error**2))), float(error.max()), len(points))


def export_unified(camera, model, field_deg, tolerance_px=1.0):
    """The fit, or ExportRefused when it misses our model by more than tolerance_px."""
    fit = fit_unified(camera, model, field_deg)
    if fit.fit_max_px > tolerance_px:
        raise ExportRefused(f"{model} misses our model by up to {fit.fit_max_px:.2f} px over "
                            f"{field_deg:.1f} deg (tolerance {tolerance_px:g} px); rerun with a "
                            "smaller --max-incidence-deg, raise --tolerance-px, or use --to json")
    return fit
