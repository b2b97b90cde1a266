"""Virtual output cameras for rectification: a pinhole view and two panoramas.

Every view is defined in its own frame with the conventions of the camera frame
(docs/conventions.md: x right, y up, looking along -z) and a rotation R that takes view rays
into the fisheye camera frame: ray_camera = R @ ray_view. `view_rotation` builds R from a
viewing direction: azimuth turns the view towards +x (right), elevation towards +y (up), roll
turns it about its own axis (positive: counter-clockwise as the viewer sees it). A fisheye
looking at the zenith (omega = 200 gon) gets a horizon panorama around its axis with
elevation -90 deg.

Pixels follow docs/conventions.md (origin at the centre of the top-left pixel). Each view maps its
pixels to unit rays (`rays`) and rays back to pixels (`project`), so a test can check that a
rectified image shows each point where the view says it should.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import image_centre_px


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def view_rotation(azimuth_deg=0.0, elevation_deg=0.0, roll_deg=0.0):
    """R (camera <- view) whose viewing axis (0, 0, -1) becomes the direction
    (sin az cos el, sin el, -cos az cos el) in the camera frame."""
    az, el, roll = np.radians([azimuth_deg, elevation_deg, roll_deg])
    return _rot_y(-az) @ _rot_x(el) @ _rot_z(roll)


def pixel_grid(width_px, height_px):
    """(H, W, 2) pixel coordinates (u, v) of every output pixel."""
    u, v = np.meshgrid(np.arange(width_px, dtype=float), np.arange(height_px, dtype=float))
    return np.stack([u, v], axis=-1)


def _to_camera(rotation, rays_view):
    return rays_view @ np.asarray(rotation).T


def _to_view(rotation, rays_cam):
    return np.asarray(rays_cam, float) @ np.asarray(rotation)


@dataclass(frozen=True)
class PerspectiveView:
    """A virtual pinhole camera: horizontal field fov_deg over width_px, square pixels."""

    width_px: int
    height_px: int
    fov_deg: float
    rotation: np.ndarray

    kind = "perspective"

    @property
    def focal_px(self):
        return (self.width_px / 2.0) / np.tan(np.radians(self.fov_deg) / 2.0)

    @property
    def K(self):
        """OpenCV camera matrix of the view (z forward, y down; same pixel origin as ours)."""
        f = self.focal_px
        cu, cv = image_centre_px(self.width_px, self.height_px)
        return np.array([[f, 0.0, cu], [0.0, f, cv], [0.0, 0.0, 1.0]])

    def rays(self, uv_px=None):
        uv = pixel_grid(self.width_px, self.height_px) if uv_px is None else np.asarray(uv_px)
        k = self.K
        x = (uv[..., 0] - k[0, 2]) / k[0, 0]
        y = -(uv[..., 1] - k[1, 2]) / k[1, 1]
        d = np.stack([x, y, -np.ones_like(x)], axis=-1)
        return _to_camera(self.rotation, d / np.linalg.norm(d, axis=-1, keepdims=True))

    def project(self, rays_cam):
        d = _to_view(self.rotation, rays_cam)
        depth = -d[..., 2]
        valid = depth > 1e-12
        safe = np.where(valid, depth, 1.0)
        k = self.K
        uv = np.stack([k[0, 2] + k[0, 0] * d[..., 0] / safe,
                       k[1, 2] - k[1, 1] * d[..., 1] / safe], axis=-1)
        return uv, valid

    def describe(self):
        return {"fov_deg": self.fov_deg, "focal_px": self.focal_px, "K": self.K.tolist()}


@dataclass(frozen=True)
class PanoramaView:
    """Cylindrical (u ~ azimuth, v ~ tan elevation) or equirectangular (v ~ elevation) view.

    The ranges are in degrees; the left and top edges of the image are azimuth_range[0] and
    elevation_range[1] (pixel edges, not centres).
    """

    kind: str
    width_px: int
    height_px: int
    azimuth_range_deg: tuple
    elevation_range_deg: tuple
    rotation: np.ndarray

    def __post_init__(self):
        if self.kind not in ("cylindrical", "equirectangular"):
            raise ValueError(f"unknown panorama {self.kind!r}")

    def _vertical(self, elevation_rad):
        """The vertical coordinate that is linear in v: elevation or its tangent."""
        return elevation_rad if self.kind == "equirectangular" else np.tan(elevation_rad)

    def _spans(self):
        a0, a1 = np.radians(self.azimuth_range_deg)
        top, bottom = (self._vertical(e) for e in np.radians(self.elevation_range_deg[::-1]))
        return a0, a1, top, bottom

    def rays(self, uv_px=None):
        uv = pixel_grid(self.width_px, self.height_px) if uv_px is None else np.asarray(uv_px)
        a0, a1, top, bottom = self._spans()
        az = a0 + (uv[..., 0] + 0.5) / self.width_px * (a1 - a0)
        h = top + (uv[..., 1] + 0.5) / self.height_px * (bottom - top)
        el = h if self.kind == "equirectangular" else np.arctan(h)
        d = np.stack([np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)], axis=-1)
        return _to_camera(self.rotation, d)

    def project(self, rays_cam):
        d = _to_view(self.rotation, rays_cam)
        a0, a1, top, bottom = self._spans()
        middle = 0.5 * (a0 + a1)
        # Wrap the azimuth into the half turn either side of the range's middle.
        az = middle + np.angle(np.exp(1j * (np.arctan2(d[..., 0], -d[..., 2]) - middle)))
        el = np.arctan2(d[..., 1], np.hypot(d[..., 0], d[..., 2]))
        u = (az - a0) / (a1 - a0) * self.width_px - 0.5
        v = (self._vertical(el) - top) / (bottom - top) * self.height_px - 0.5
        e0, e1 = np.radians(self.elevation_range_deg)
        valid = (az >= min(a0, a1)) & (az <= max(a0, a1)) & (el >= e0) & (el <= e1)
        return np.stack([u, v], axis=-1), valid

    def describe(self):
        return {"azimuth_range_deg": list(self.azimuth_range_deg),
                "elevation_range_deg": list(self.elevation_range_deg)}
