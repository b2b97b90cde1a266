"""Projection difference of two calibrations of one lens (docs/uncertainty.md).

Each node of a pixel grid of camera A inside the chosen field is unprojected with A, turned by
the rotation R that best maps A's camera frame onto B's, and projected with B; the difference
to the same sensor point in B's pixels is the map. R is solved by Kabsch on the rays of the two
unprojections, then refined on the pixel residuals themselves (least squares over a rotation
vector), so it is the rotation that minimises the RMS the map reports.

Cameras are any objects with width_px, height_px, project_px(points_cam) -> (uv, ok) and
unproject_px(uv) -> (rays, ok) in our camera frame (pipeline.camera.Camera, or the foreign
models of pipeline.use.foreign). Image sizes of one sensor may differ (binning, a resized
copy): pixels are mapped by the ratio of the widths about the sensor's top-left corner,
u_B = (u_A + 0.5) s - 0.5, and differences are reported in A's pixels.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pipeline.errors import InputError
from pipeline.orient.geometry import rotation_from_vector
from pipeline.quality.grid import PixelGrid, pixel_grid

ASPECT_TOLERANCE = 0.01


def pixel_scale(camera_a, camera_b):
    """s = W_B / W_A; InputError if the aspect ratios differ (not one sensor)."""
    s = camera_b.width_px / camera_a.width_px
    if abs(camera_b.height_px / camera_a.height_px - s) > ASPECT_TOLERANCE * s:
        raise InputError(f"image sizes {camera_a.width_px} x {camera_a.height_px} and "
                         f"{camera_b.width_px} x {camera_b.height_px} are not one sensor "
                         "(aspect ratios differ); diff compares calibrations of one camera")
    return s


def kabsch(source, target, weights=None):
    """Rotation R (3, 3) minimising sum w |R source - target|^2 over unit vectors (N, 3)."""
    w = np.ones(len(source)) if weights is None else weights
    h = (source * w[:, None]).T @ target
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def _residuals(camera_b, rays_a, uv_b, rotation):
    q, ok = camera_b.project_px(rays_a @ rotation.T)
    return q - uv_b, ok


def fit_rotation(camera_b, rays_a, uv_b):
    """R minimising the pixel differences of B's projection of R rays_a from uv_b."""
    rays_b, ok_b = camera_b.unproject_px(uv_b)
    if ok_b.sum() < 3:
        raise InputError("camera B images none of camera A's field; are they one lens?")
    start = kabsch(rays_a[ok_b], rays_b[ok_b])

    def residual(theta):
        d, ok = _residuals(camera_b, rays_a, uv_b, start @ rotation_from_vector(theta))
        return np.where(ok[:, None], d, 0.0).ravel()

    theta = least_squares(residual, np.zeros(3), method="lm", x_scale=1e-3).x
    return start @ rotation_from_vector(theta)


@dataclass(frozen=True)
class DiffMap:
    grid: PixelGrid          # camera A's grid inside the field
    diff_px: np.ndarray      # (M,) in A's pixels, NaN where B cannot image the ray
    rotation: np.ndarray     # (3, 3) camera A frame -> camera B frame
    pixel_scale: float       # W_B / W_A
    field_deg: float

    @property
    def valid(self):
        return np.isfinite(self.diff_px)

    @property
    def rms_px(self):
        return float(np.sqrt(np.mean(self.diff_px[self.valid] ** 2)))

    @property
    def max_px(self):
        return float(self.diff_px[self.valid].max())

    @property
    def rotation_deg(self):
        # atan2 of sin and cos: arccos of the trace alone turns a rounding-level rotation
        # into ~1e-6 deg (arccos(1 - 1e-16) = 1.5e-8 rad)
        r = self.rotation
        sin = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        cos = (np.trace(r) - 1.0) / 2.0
        return float(np.degrees(np.arctan2(sin, cos)))

    def summary(self):
        """diff.json: rms_px, max_px, max_incidence_deg (of the grid), rotation_deg."""
        return {"rms_px": self.rms_px, "max_px": self.max_px,
                "max_incidence_deg": float(self.grid.incidence_deg[self.valid].max()),
                "rotation_deg": self.rotation_deg, "pixel_scale": self.pixel_scale,
                "field_deg": self.field_deg, "n_pixels": int(self.valid.sum()),
                "n_not_imaged_by_b": int((~self.valid).sum())}


def projection_diff(camera_a, camera_b, field_deg, n=50):
    """The DiffMap of B against A over A's n x n grid up to field_deg incidence."""
    scale = pixel_scale(camera_a, camera_b)
    grid = pixel_grid(camera_a, n, field_deg)
    if len(grid.uv) < 3:
        raise InputError(f"camera A maps no pixel of its {n} x {n} grid to a ray within "
                         f"{field_deg:.1f} deg")
    uv_b = (grid.uv + 0.5) * scale - 0.5
    rotation = fit_rotation(camera_b, grid.rays, uv_b)
    d, ok = _residuals(camera_b, grid.rays, uv_b, rotation)
    diff = np.where(ok, np.linalg.norm(d, axis=-1) / scale, np.nan)
    if not ok.any():
        raise InputError("camera B images none of camera A's field; are they one lens?")
    return DiffMap(grid, diff, rotation, scale, float(field_deg))
