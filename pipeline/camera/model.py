"""Camera-frame projection: points (..., 3) -> image mm (..., 2), its Jacobians and inverse.

The camera looks along -z (docs/conventions.md). Parameters are (..., 10) arrays in PARAM_NAMES
order so that one call serves many images with different interior orientations.
"""

from dataclasses import dataclass, field

import numpy as np

from pipeline.camera import additional
from pipeline.camera.additional import PARAM_INDEX, PARAM_NAMES
from pipeline.camera.frames import image_mm_to_pixel, pixel_to_image_mm
from pipeline.camera.projections import get_projection


def parameter_vector(values=None, **kwargs):
    """A (10,) parameter array from a {name: value} mapping; absent names are zero."""
    merged = dict(values or {}, **kwargs)
    unknown = set(merged) - set(PARAM_NAMES)
    if unknown:
        raise KeyError(f"unknown camera parameter(s) {sorted(unknown)}; valid: {PARAM_NAMES}")
    vec = np.zeros(len(PARAM_NAMES))
    for name, value in merged.items():
        vec[PARAM_INDEX[name]] = float(value)
    return vec


def incidence_angle(points_cam):
    """alpha = atan2(sqrt(x^2 + y^2), -z) in radians, valid up to 180 degrees."""
    p = np.asarray(points_cam, dtype=float)
    return np.arctan2(np.hypot(p[..., 0], p[..., 1]), -p[..., 2])


def _reduced(projection, points_cam, params):
    """Ideal reduced coordinates as components xb, yb (...) of the broadcast shape, with the
    validity mask, the unit ray (ux, uy, uz), 1 / |P|, t = cos(alpha) (1 where invalid) and
    h(t), and the broadcast params (..., 10). Components, not (..., 3) broadcasting: ~3 x
    faster on the arrays of a block."""
    p = np.asarray(points_cam, dtype=float)
    shape = np.broadcast_shapes(p.shape[:-1], params.shape[:-1])
    p = np.broadcast_to(p, shape + (3,))
    params = np.broadcast_to(params, shape + (params.shape[-1],))
    norm = np.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2 + p[..., 2] ** 2)
    inv = 1.0 / np.where(norm > 0, norm, 1.0)
    ux, uy, uz = p[..., 0] * inv, p[..., 1] * inv, p[..., 2] * inv
    t = -uz
    valid = (norm > 0) & projection.valid_incidence(np.arccos(np.clip(t, -1.0, 1.0)))
    t = np.where(valid, t, 1.0)  # finite placeholders where invalid (masked)
    h = projection.h(t)
    ch = params[..., 0] * h
    return ch * ux, ch * uy, valid, (ux, uy, uz), inv, t, h, params


def project(model, points_cam, params):
    """Image coordinates x', y' in mm (..., 2) and a validity mask (..., ).

    Invalid points (outside the model's incidence range, behind a perspective camera, or at
    the projection centre) get finite placeholder coordinates; always use the mask.
    """
    projection = get_projection(model)
    xb, yb, valid, *_, params = _reduced(projection, points_cam,
                                         np.asarray(params, dtype=float))
    dx, dy, _ = additional.correction_terms(xb, yb, params, derivatives=False)
    return np.stack([params[..., 1] + xb + dx, params[..., 2] + yb + dy], axis=-1), valid


def project_with_jacobians(model, points_cam, params):
    """Like :func:`project`, plus dq_dparams (..., 2, 10) and dq_dpoint (..., 2, 3).

    Computed on component arrays (x, y, z each (...)): for the 90,000 observations of a
    block, (..., 2, 3) broadcasting and batched 2 x 2 products cost several times more."""
    projection = get_projection(model)
    xb, yb, valid, (ux, uy, uz), inv, t, h, params = _reduced(
        projection, points_cam, np.asarray(params, dtype=float))
    shape = xb.shape
    c = params[..., 0]
    ch = c * h
    dh = projection.dh_dt(t)
    dx, dy, (mxx, mxy, myx, myy) = additional.correction_terms(xb, yb, params)
    mxx, myy = mxx + 1.0, myy + 1.0  # dq/db = I + d correction / db
    xy = np.stack([params[..., 1] + xb + dx, params[..., 2] + yb + dy], axis=-1)

    # db/dP = c [h'(t) q dt/dP^T + h dq/dP] with q = (ux, uy), dt/dP = (-e_z - t u) / |P|,
    # dq/dP = (I[:2] - q u^T) / |P|.
    g = c * dh * inv
    cx, cy = g * ux, g * uy  # c h' q / |P|
    dt = (-t * ux, -t * uy, -1.0 - t * uz)
    hi = ch * inv
    u = (ux, uy, uz)
    dbx = [cx * dt[k] - hi * ux * u[k] for k in range(3)]
    dby = [cy * dt[k] - hi * uy * u[k] for k in range(3)]
    dbx[0] = dbx[0] + hi
    dby[1] = dby[1] + hi
    dq_dpoint = np.empty(shape + (2, 3))
    for k in range(3):
        dq_dpoint[..., 0, k] = mxx * dbx[k] + mxy * dby[k]
        dq_dpoint[..., 1, k] = myx * dbx[k] + myy * dby[k]
    dq_dparams = np.empty(shape + (2, len(PARAM_NAMES)))
    dq_dparams[..., 0, 0] = (mxx * ux + mxy * uy) * h  # db/dc = h q
    dq_dparams[..., 1, 0] = (myx * ux + myy * uy) * h
    dq_dparams[..., :, 1:3] = np.eye(2)
    additional.dcorrection_dap_into(dq_dparams[..., 3:], xb, yb)
    return xy, valid, dq_dparams, dq_dpoint


def unproject(model, xy_mm, params, max_iter=50, tol_mm=1e-10):
    """Unit rays (..., 3) in the camera frame for image points in mm, and a validity mask.

    The additional parameters are inverted iteratively to tol_mm; the mask is False where
    that did not converge or the radius lies beyond what the model can image.
    """
    projection = get_projection(model)
    params = np.asarray(params, dtype=float)
    reduced = np.asarray(xy_mm, dtype=float) - params[..., 1:3]
    b, converged = additional.remove_correction(reduced, params, max_iter, tol_mm)
    rb = np.hypot(b[..., 0], b[..., 1])
    alpha, reachable = projection.incidence(rb, params[..., 0])
    valid = converged & reachable & projection.valid_incidence(alpha)
    safe = np.where(rb > 0, rb, 1.0)
    s = np.sin(alpha)
    ray = np.stack([s * b[..., 0] / safe, s * b[..., 1] / safe, -np.cos(alpha)], axis=-1)
    return ray, valid


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: model name, sensor and the ten parameters (docs/conventions.md)."""

    model: str
    width_px: int
    height_px: int
    pixel_size_mm: float
    params: np.ndarray = field(default_factory=lambda: np.zeros(len(PARAM_NAMES)))

    def __post_init__(self):
        get_projection(self.model)  # fail early on an unknown model
        object.__setattr__(self, "params", np.asarray(self.params, dtype=float))

    @classmethod
    def from_parameters(cls, model, width_px, height_px, pixel_size_mm, parameters):
        return cls(model, width_px, height_px, pixel_size_mm, parameter_vector(parameters))

    def parameter_dict(self):
        return {name: float(v) for name, v in zip(PARAM_NAMES, self.params)}

    def project_mm(self, points_cam):
        return project(self.model, points_cam, self.params)

    def project_px(self, points_cam):
        """Pixel coordinates and a mask that is also False off the sensor."""
        xy, valid = self.project_mm(points_cam)
        uv = self.mm_to_px(xy)
        return uv, valid & self.on_sensor(uv)

    def unproject_px(self, uv_px, **kwargs):
        return unproject(self.model, self.px_to_mm(uv_px), self.params, **kwargs)

    def on_sensor(self, uv_px):
        uv = np.asarray(uv_px)
        return ((uv[..., 0] >= -0.5) & (uv[..., 0] <= self.width_px - 0.5)
                & (uv[..., 1] >= -0.5) & (uv[..., 1] <= self.height_px - 0.5))

    def px_to_mm(self, uv_px):
        return pixel_to_image_mm(uv_px, self.width_px, self.height_px, self.pixel_size_mm)

    def mm_to_px(self, xy_mm):
        return image_mm_to_pixel(xy_mm, self.width_px, self.height_px, self.pixel_size_mm)


def nominal_camera(camera_cfg):
    """The camera a config's camera section describes before calibration: c = c_mm, the
    principal point at the sensor centre, no distortion (start values, identification)."""
    return Camera(camera_cfg.model, camera_cfg.width_px, camera_cfg.height_px,
                  camera_cfg.pixel_size_mm, parameter_vector(c=camera_cfg.c_mm))
