"""Fit OpenCV's camera models to a calibrated camera, for software that knows only those.

Both OpenCV models see a ray through its normalised coordinates (x/z, y/z): the fisheye model
(Kannala-Brandt, theta = atan(r/z)) and the rational one (k1..k6, p1, p2) can only represent
rays in front of the camera, below 90 deg. The fit is a least-squares match of pixels over
the calibrated field; the reported fit_rms_px and fit_max_px are the pixel differences between
the OpenCV model and ours there. Where the field reaches 90 deg, or the fit misses by more
than a tolerance, the export is refused with the angle up to which the model does hold.

Frames: OpenCV's camera looks along +z with y down, ours along -z with y up (docs/conventions.md),
so (x, y, z)_opencv = (x, -y, -z). Pixels: OpenCV's origin is the centre of the top-left pixel,
as ours; COLMAP's is that pixel's top-left corner (+0.5 px).
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pipeline.camera import image_mm_to_pixel, incidence_angle, object_to_camera
from pipeline.errors import PipelineError

MODELS = ("opencv-fisheye", "opencv-rational")
N_DIST = {"opencv-fisheye": 4, "opencv-rational": 8}
OPENCV_LIMIT_DEG = 90.0


class ExportRefused(PipelineError):
    """The target format cannot represent the camera over the requested field (exit 1)."""

    exit_code = 1


def to_opencv_frame(points_cam):
    return np.asarray(points_cam, float) * np.array([1.0, -1.0, -1.0])


def project_opencv(model, points_cv, K, D):
    """Pixels of OpenCV-frame points (..., 3) through cv2.fisheye / cv2 rational equations."""
    p = np.asarray(points_cv, float)
    a, b = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    r2 = a * a + b * b
    if model == "opencv-fisheye":
        r = np.sqrt(r2)
        theta = np.arctan(r)
        t2 = theta * theta
        theta_d = theta * (1 + t2 * (D[0] + t2 * (D[1] + t2 * (D[2] + t2 * D[3]))))
        scale = np.where(r > 1e-12, theta_d / np.where(r > 1e-12, r, 1.0), 1.0)
        xd, yd = a * scale, b * scale
    else:
        k1, k2, p1, p2, k3, k4, k5, k6 = D
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = a * radial + 2 * p1 * a * b + p2 * (r2 + 2 * a * a)
        yd = b * radial + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=-1)


def sensor_field_deg(camera, samples=241):
    """Largest incidence angle the sensor images: over a pixel grid including its border."""
    u, v = np.meshgrid(np.linspace(-0.5, camera.width_px - 0.5, samples),
                       np.linspace(-0.5, camera.height_px - 0.5, samples))
    rays, valid = camera.unproject_px(np.stack([u, v], axis=-1))
    if not valid.any():
        raise ExportRefused("no pixel of the sensor maps to a ray; check the camera parameters")
    return float(np.degrees(incidence_angle(rays[valid]).max()))


def observed_field_deg(cameras):
    """Largest incidence of the adjusted points that image onto the sensor, over the images
    with known exterior orientation: the field the calibration saw. None without points."""
    largest = None
    for image, exterior in cameras.exterior.items():
        if not len(cameras.points_m):
            break
        camera = cameras.for_image(image)
        points_cam = object_to_camera(cameras.points_m, exterior)
        _, seen = camera.project_px(points_cam)
        if seen.any():
            alpha = float(np.degrees(incidence_angle(points_cam[seen]).max()))
            largest = alpha if largest is None else max(largest, alpha)
    return largest


def field_rays(camera, max_incidence_deg, samples=161):
    """Rays of a pixel grid over the sensor up to max_incidence_deg and their exact pixels."""
    u, v = np.meshgrid(np.linspace(0, camera.width_px - 1, samples),
                       np.linspace(0, camera.height_px - 1, samples))
    rays, valid = camera.unproject_px(np.stack([u, v], axis=-1).reshape(-1, 2))
    keep = valid & (np.degrees(incidence_angle(rays)) <= max_incidence_deg)
    rays = rays[keep]
    uv, ok = camera.project_px(rays)  # exact forward pixels, not the unprojection's input
    return rays[ok], uv[ok]


@dataclass(frozen=True)
class OpenCVFit:
    """An OpenCV camera fitted to ours: K (3, 3), D, and its errors over the fitted field."""

    model: str
    width_px: int
    height_px: int
    K: np.ndarray
    D: np.ndarray
    max_incidence_deg: float
    fit_rms_px: float
    fit_max_px: float
    n_rays: int

    @property
    def fov_deg(self):
        """Full field of view of the fit: twice the largest incidence angle."""
        return 2.0 * self.max_incidence_deg


def fit_rays(camera, max_incidence_deg, samples):
    """(OpenCV-frame rays (N, 3), exact pixels (N, 2)) for an export fit; ExportRefused when
    the field holds too few sensor rays to fit a model."""
    rays, uv = field_rays(camera, max_incidence_deg, samples)
    if len(rays) < 50:
        raise ExportRefused(f"only {len(rays)} sensor rays within {max_incidence_deg:.1f} deg; "
                            "choose a larger --max-incidence-deg")
    return to_opencv_frame(rays), uv


def _start(camera):
    f = camera.params[0] / camera.pixel_size_mm
    cx, cy = image_mm_to_pixel(camera.params[1:3], camera.width_px, camera.height_px,
                               camera.pixel_size_mm)
    return f, float(cx), float(cy)


def _unpack(x):
    K = np.array([[x[0], 0.0, x[2]], [0.0, x[1], x[3]], [0.0, 0.0, 1.0]])
    return K, x[4:]


def fit_opencv(camera, model, max_incidence_deg, samples=161):
    """Least-squares fit of `model` (MODELS) to `camera` over the rays of a samples x samples
    pixel grid up to max_incidence_deg."""
    if model not in MODELS:
        raise ValueError(f"unknown OpenCV model {model!r}; valid: {', '.join(MODELS)}")
    if max_incidence_deg >= OPENCV_LIMIT_DEG:
        raise ValueError("OpenCV models need rays below 90 deg")
    points, uv = fit_rays(camera, max_incidence_deg, samples)
    f, cx, cy = _start(camera)
    x0 = np.r_[f, f, cx, cy, np.zeros(N_DIST[model])]

    def residual(x):
        K, D = _unpack(x)
        return (project_opencv(model, points, K, D) - uv).ravel()

    solution = least_squares(residual, x0, method="lm", x_scale="jac", max_nfev=2000)
    K, D = _unpack(solution.x)
    error = np.linalg.norm(project_opencv(model, points, K, D) - uv, axis=-1)
    return OpenCVFit(model, camera.width_px, camera.height_px, K, D, float(max_incidence_deg),
                     float(np.sqrt(np.mean(error**2))), float(error.max()), len(points))


def holds_up_to_deg(camera, model, tolerance_px, upper_deg, steps=8, samples=81):
    """Largest incidence (to within 90/2^steps deg) up to which the fit stays in tolerance,
    by bisection on a coarser ray grid than the export's own fit."""
    lo, hi = 0.0, min(upper_deg, OPENCV_LIMIT_DEG - 0.1)
    if fit_opencv(camera, model, hi, samples).fit_max_px <= tolerance_px:
        return hi
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        try:
            ok = fit_opencv(camera, model, mid, samples).fit_max_px <= tolerance_px
        except ExportRefused:  # too few rays so close to the axis: treat as holding
            ok = True
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def export_fit(camera, model, field_deg, tolerance_px=1.0):
    """The fit over the calibrated field, or ExportRefused saying up to which angle it holds."""
    name = {"opencv-fisheye": "OpenCV fisheye", "opencv-rational": "OpenCV rational"}[model]
    if field_deg >= OPENCV_LIMIT_DEG:
        limit = holds_up_to_deg(camera, model, tolerance_px, field_deg)
        raise ExportRefused(
            f"the calibrated field reaches {field_deg:.1f} deg, but {name} cannot represent "
            f"rays at or beyond 90 deg (it uses atan(r/z)); it holds up to {limit:.1f} deg "
            f"within {tolerance_px:g} px: rerun with --max-incidence-deg {limit:.1f} to export "
            "that part of the field, or use --to json")
    fit = fit_opencv(camera, model, field_deg)
    if fit.fit_max_px > tolerance_px:
        limit = holds_up_to_deg(camera, model, tolerance_px, field_deg)
        raise ExportRefused(
            f"{name} misses our model by up to {fit.fit_max_px:.2f} px over {field_deg:.1f} deg "
            f"(tolerance {tolerance_px:g} px); it holds up to {limit:.1f} deg: rerun with "
            f"--max-incidence-deg {limit:.1f}, raise --tolerance-px, or use --to json")
    return fit
