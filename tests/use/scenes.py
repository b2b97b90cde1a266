"""Small synthetic fisheye images of known geometry, rendered through our own model.

Every pixel's ray comes from Camera.unproject_px; edges and discs are anti-aliased with a
symmetric one-pixel ramp, so their image positions carry no rendering bias.
"""

import json

import numpy as np
from scipy.special import erf

from pipeline.camera import PAPER_LENS, Camera, parameter_vector
from tests.results_factory import estimates, point, results_for

# The paper's equisolid lens (pipeline.camera.PAPER_LENS) on a 36 x 24 mm sensor, sampled coarsely
# (720 x 480 px of 0.05 mm) to keep the tests fast; small B and C terms on top.
PAPER = dict(PAPER_LENS, B1=1.0e-5, B2=-2.0e-5, C1=1.0e-4, C2=-5.0e-5)


def fisheye_camera():
    return Camera("equisolid", 720, 480, 0.05, parameter_vector(PAPER))


def results_dict(camera, per_image=None, images=None, points=None, **extra):
    """A results.json dict (docs/conventions.md) holding `camera`, through the codec."""
    return results_for(
        camera, std=0.001, **extra,
        interior_per_image={k: estimates(v) for k, v in (per_image or {}).items()},
        images={k: estimates(v) for k, v in (images or {}).items()},
        points={k: point([v[a]["value"] for a in "XYZ"]) for k, v in (points or {}).items()},
    ).to_json()


def write_results(path, camera, **kwargs):
    path.write_text(json.dumps(results_dict(camera, **kwargs)), encoding="utf-8")
    return path


def _pixel_rays(camera):
    """Rays of every pixel inside the image circle (outside it the inversion of the
    additional parameters need not converge; those pixels stay black)."""
    u, v = np.meshgrid(np.arange(camera.width_px, dtype=float),
                       np.arange(camera.height_px, dtype=float))
    uv = np.stack([u, v], axis=-1)
    xy = camera.px_to_mm(uv) - camera.params[1:3]
    inside = np.hypot(xy[..., 0], xy[..., 1]) < 1.9 * camera.params[0]
    rays = np.zeros(uv.shape[:-1] + (3,))
    rays[inside], valid = camera.unproject_px(uv[inside])
    full = np.zeros(inside.shape, bool)
    full[inside] = valid
    return rays, full


def edge_image(camera, point, direction, dark=0.2, bright=0.8, blur_px=1.5):
    """Two flat walls meeting in the 3D line point + t * direction (camera frame), the edge
    blurred by a Gaussian of blur_px (an erf profile: symmetric, so interpolation between
    samples does not move its midpoint)."""
    rays, valid = _pixel_rays(camera)
    normal = np.cross(point, direction)
    g = rays @ (normal / np.linalg.norm(normal))
    gu, gv = np.gradient(g, axis=1), np.gradient(g, axis=0)
    distance_px = g / np.maximum(np.hypot(gu, gv), 1e-12)  # signed distance to the edge, px
    coverage = 0.5 * (1.0 + erf(distance_px / (np.sqrt(2.0) * blur_px)))
    return np.where(valid, dark + (bright - dark) * coverage, 0.0).astype(np.float32)


def blob_image(camera, view, centres_view_px, sigma_px=1.2):
    """Fisheye image whose rectification into `view` shows round Gaussian blobs of sigma_px
    at the given view pixels: each fisheye pixel is traced back through the inverse model
    (unproject), the opposite road to the forward-model remap tables under test. A disc
    drawn round in the fisheye image would not be round in the view, and its centroid
    would move by the curvature of the mapping (0.1-0.3 px here), not by a rectifier error.
    """
    rays, valid = _pixel_rays(camera)
    uv_view, seen = view.project(rays)
    image = np.zeros(valid.shape, np.float32)
    for centre in np.asarray(centres_view_px, float):
        d2 = ((uv_view - centre) ** 2).sum(axis=-1)
        image += np.where(valid & seen, np.exp(-0.5 * d2 / sigma_px**2), 0.0).astype(np.float32)
    return image


def centroids(image, around_uv, window_px):
    """Intensity-weighted centroids in square windows around approximate positions."""
    out = []
    for cu, cv in np.asarray(around_uv):
        u0, v0 = int(round(cu)), int(round(cv))
        patch = image[v0 - window_px:v0 + window_px + 1, u0 - window_px:u0 + window_px + 1]
        vs, us = np.mgrid[v0 - window_px:v0 + window_px + 1, u0 - window_px:u0 + window_px + 1]
        w = patch.astype(float)
        out.append([(w * us).sum() / w.sum(), (w * vs).sum() / w.sum()])
    return np.array(out)


def edge_crossings(image, level):
    """Per row, the subpixel column where a single rising or falling edge crosses `level`."""
    rows, cols = [], []
    for v, row in enumerate(image.astype(float)):
        above = row > level
        change = np.flatnonzero(above[1:] != above[:-1])
        if len(change) != 1:
            continue
        k = change[0]
        rows.append(v)
        cols.append(k + (level - row[k]) / (row[k + 1] - row[k]))
    return np.array(rows, float), np.array(cols)
