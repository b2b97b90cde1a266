"""Eccentricity of circular targets: the centre of a circle's image minus the image of its centre.

A detector measures the centre of the disc's image; the collinearity equations project the
disc's centre. The two differ under perspective (the circle's image is an ellipse whose centre
is not the projected centre) and more so under a fisheye projection. The offset is computed
numerically through the camera model, so it holds for every model and distortion and past 90
degrees of incidence wherever the model does: the rim is sampled in 3-D, projected, and the
area centroid of the projected rim (a polygon, refined by one Richardson step) taken as the
centre the detector measures. (The
detector's ellipse-model fit and the area centroid agree to first order in the departure of
the image from an ellipse, and a symmetric blur leaves the centroid in place; docs/adjustment.md
"Eccentricity" shows them agree on renders.)

Vectorised over any leading shape (..., ) of observations: no loop over points or rim samples.
"""

from typing import NamedTuple

import numpy as np

from pipeline.camera.frames import rotation_matrix
from pipeline.camera.model import project

# Rim points. A polygon's centroid misses the curved region's by O(1 / samples^2); the
# Richardson step over the polygon and its every-second-vertex half makes it O(1 / samples^4):
# under 1e-4 px on a 250 px disc image (against tests/camera/test_eccentricity.py's integral).
RIM_SAMPLES = 64


def plane_axes(normal):
    """Two unit vectors (..., 3) spanning the plane with unit normal (..., 3), right-handed."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    # Cross with the coordinate axis least aligned with n: never near-parallel.
    helper = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    a = np.cross(n, helper)
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    return a, np.cross(n, a)


def rim_points(centre, normal, radius, samples=RIM_SAMPLES):
    """(..., samples, 3) points of the circle of `radius` about `centre` normal to `normal`."""
    a, b = plane_axes(normal)
    t = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    r = np.asarray(radius, dtype=float)[..., None]
    rim = np.cos(t)[:, None] * (r * a)[..., None, :]
    rim += np.sin(t)[:, None] * (r * b)[..., None, :]
    rim += np.asarray(centre, dtype=float)[..., None, :]
    return rim


def polygon_centroid(xy):
    """Area centroid (..., 2) and signed area (..., ) of closed polygons (..., K, 2)."""
    x, y = xy[..., 0], xy[..., 1]
    x1, y1 = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)
    cross = x * y1 - x1 * y
    area = cross.sum(-1) / 2.0
    safe = np.where(area != 0, area, 1.0)
    cx = ((x + x1) * cross).sum(-1) / (6.0 * safe)
    cy = ((y + y1) * cross).sum(-1) / (6.0 * safe)
    return np.stack([cx, cy], axis=-1), area


class DiscImage(NamedTuple):
    offset_mm: np.ndarray   # (..., 2) centroid of the disc's image minus the projected centre
    area_mm2: np.ndarray    # (..., ) area of the disc's image
    valid: np.ndarray       # (..., ) False where the centre or any rim point cannot be imaged


def disc_image_mm(model, centre_cam, normal_cam, radius, params, samples=RIM_SAMPLES):
    """The DiscImage of discs with centres and unit normals (..., 3) in the camera frame and
    radius (...,) in the same unit; params (..., 10) or (10,) as for
    :func:`pipeline.camera.project`. Invalid entries hold zeros."""
    params = np.asarray(params, dtype=float)
    centre = np.asarray(centre_cam, dtype=float)
    rim = rim_points(centre, normal_cam, radius, samples)
    xy_rim, ok_rim = project(model, rim, params[..., None, :])
    xy_centre, ok_centre = project(model, centre, params)
    # About the projected centre: the shoelace sums of a disc image of a few px at 10 mm
    # from the image centre would otherwise lose 1e-5 px to cancellation.
    xy_rim -= xy_centre[..., None, :]
    centroid, area = polygon_centroid(xy_rim)
    coarse, coarse_area = polygon_centroid(xy_rim[..., ::2, :])
    centroid = (4.0 * centroid - coarse) / 3.0
    area = np.abs(4.0 * area - coarse_area) / 3.0
    valid = ok_centre & ok_rim.all(-1) & (area != 0)
    return DiscImage(np.where(valid[..., None], centroid, 0.0),
                     np.where(valid, area, 0.0), valid)


def disc_image_object_mm(model, centre_obj, normal_obj, radius, exterior, params,
                         samples=RIM_SAMPLES, rotation=None):
    """:func:`disc_image_mm` for object-space centres and normals (..., 3) seen from
    exterior orientations (..., 6) (X0, Y0, Z0 in m, omega, phi, kappa in radians);
    `rotation` (..., 3, 3), their rotation matrices if the caller has them."""
    e = np.asarray(exterior, dtype=float)
    r = rotation_matrix(e[..., 3:6]) if rotation is None else rotation
    centre_cam = np.einsum("...ji,...j->...i", r, np.asarray(centre_obj, dtype=float) - e[..., :3])
    normal_cam = np.einsum("...ji,...j->...i", r, np.asarray(normal_obj, dtype=float))
    return disc_image_mm(model, centre_cam, normal_cam, radius, params, samples)


def eccentricity_mm(model, centre_cam, normal_cam, radius, params, samples=RIM_SAMPLES):
    """(offset (..., 2) mm, valid (...,)) of :func:`disc_image_mm`."""
    image = disc_image_mm(model, centre_cam, normal_cam, radius, params, samples)
    return image.offset_mm, image.valid


def eccentricity_object_mm(model, centre_obj, normal_obj, radius, exterior, params,
                           samples=RIM_SAMPLES):
    """(offset (..., 2) mm, valid (...,)) of :func:`disc_image_object_mm`."""
    image = disc_image_object_mm(model, centre_obj, normal_obj, radius, exterior, params,
                                 samples)
    return image.offset_mm, image.valid


def mm_to_px_offset(offset_mm, pixel_size_mm):
    """An image-mm offset (x' right, y' up) as a pixel offset (u right, v down)."""
    offset = np.asarray(offset_mm, dtype=float) / pixel_size_mm
    return np.stack([offset[..., 0], -offset[..., 1]], axis=-1)
