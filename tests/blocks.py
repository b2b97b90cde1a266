"""Synthetic observation-level blocks with known truth, for tests and benchmarks.

No images: points are projected exactly with pipeline.camera, optionally with Gaussian noise.
`room_block` is the paper's setting (targets on the faces of a room, fisheye stations inside
looking up, down and sideways, rays beyond 90 degrees); `hall_block` is a large block of the
size of a real photogrammetric project, for timing.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import (
    PAPER_LENS,
    angles_from_matrix,
    incidence_angle,
    parameter_vector,
    rotation_matrix,
)
from pipeline.config import CameraConfig
from pipeline.io import Observations, Reference
from pipeline.orient.geometry import camera_points, project_px

# The paper's equisolid resection plus small decentering and affinity terms.
TRUTH_PARAMS = parameter_vector(PAPER_LENS, B1=2.0e-5, B2=-1.5e-5, C1=1.0e-4, C2=-5.0e-5)
SENSOR = (4500, 3000, 0.008)


@dataclass(frozen=True)
class Block:
    observations: Observations
    reference: Reference
    exteriors: np.ndarray   # (n_images, 6) m, rad
    params: np.ndarray      # (n_images, 10) truth per image
    camera: CameraConfig
    image_names: tuple


def look_rotation(direction, up_hint=(0.0, 0.0, 1.0), roll_rad=0.0):
    """R (camera to object) of a camera whose axis (-z) points along `direction`."""
    back = -np.asarray(direction, float)
    back /= np.linalg.norm(back)
    up = np.asarray(up_hint, float)
    if abs(back @ up) > 0.99:
        up = np.array([0.0, 1.0, 0.0])
    x = np.cross(up, back)
    x /= np.linalg.norm(x)
    y = np.cross(back, x)
    base = np.stack([x, y, back], axis=1)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    return base @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def box_points(rng, n, size):
    """n points uniformly on the faces of the box [0, size], area-weighted."""
    sx, sy, sz = size
    areas = np.array([sy * sz, sy * sz, sx * sz, sx * sz, sx * sy, sx * sy])
    face = rng.choice(6, size=n, p=areas / areas.sum())
    uvw = rng.uniform(0.05, 0.95, size=(n, 3)) * np.array(size)
    axis = face // 2
    uvw[np.arange(n), axis] = np.where(face % 2 == 0, 0.0, np.array(size)[axis])
    return uvw


def crowded_points(rng, n, size, twins, spacing_m=(0.025, 0.04)):
    """box_points plus `twins` neighbours of some of them, spacing_m apart on the same face:
    near-ambiguous targets (a fifth of a degree from 2 m) for multi-image matching."""
    points = box_points(rng, n, size)
    pick = rng.choice(n, twins, replace=False)
    step = rng.normal(size=(twins, 3))
    on_face = np.isclose(points[pick], 0.0) | np.isclose(points[pick], np.array(size))
    step[on_face] = 0.0
    step *= rng.uniform(*spacing_m, (twins, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
    return np.vstack([points, points[pick] + step])


def _observe(rng, points, exteriors, params, camera, noise_px, min_rays, max_incidence_deg):
    sensor = (camera.width_px, camera.height_px, camera.pixel_size_mm)
    rot = rotation_matrix(exteriors[:, 3:])
    uv, valid = project_px(camera.model, sensor, points[None], rot[:, None],
                           exteriors[:, None, :3], params[:, None])
    alpha = incidence_angle(camera_points(points[None], rot[:, None], exteriors[:, None, :3]))
    on = (valid & (alpha <= np.radians(max_incidence_deg))
          & (uv[..., 0] >= 0) & (uv[..., 0] <= sensor[0] - 1)
          & (uv[..., 1] >= 0) & (uv[..., 1] <= sensor[1] - 1))
    on &= on.sum(0) >= min_rays
    img, pt = np.nonzero(on)
    uv = uv[img, pt] + rng.normal(0.0, noise_px, size=(len(img), 2)) * (noise_px > 0)
    return img, pt, uv


def make_block(rng, points, exteriors, params, camera, noise_px=0.0, min_rays=2,
               roles=None, sigma_m=None, max_incidence_deg=95.0, names=None, ids=None):
    """A Block from truth arrays: observations of every point imaged on the sensor within
    max_incidence_deg of the axis (the paper's Nikkor 8 mm sees 180 degrees plus a little).
    Images are img00, img01 ... and points P0, P1 ... unless `names` and `ids` say otherwise."""
    n_img = len(exteriors)
    params = np.broadcast_to(params, (n_img, 10)).copy()
    img, pt, uv = _observe(rng, points, exteriors, params, camera, noise_px, min_rays,
                           max_incidence_deg)
    names = tuple(names or (f"img{i:02d}" for i in range(n_img)))
    ids = tuple(ids or (f"P{i}" for i in range(len(points))))
    obs = Observations(tuple(names[i] for i in img), tuple(ids[i] for i in pt), uv,
                       np.full((len(img), 2), np.nan), {})
    sigma = np.full((len(points), 3), np.nan) if sigma_m is None else sigma_m
    ref = Reference(ids, points.copy(), sigma, tuple(roles or ["control"] * len(points)))
    return Block(obs, ref, exteriors, params, camera, names)


def room_exteriors(size=(4.0, 5.0, 3.0)):
    """Ten stations: up, down, four horizontal (incl. along +-X, the omega-phi-kappa gimbal
    lock), and four oblique, at different places in the room."""
    sx, sy, sz = size
    centre = np.array([sx / 2, sy / 2, sz / 2])
    setups = [
        ((0, 0, 1), (0.0, 0.0, 0.0), 0.0),
        ((0, 0, -1), (0.3, -0.4, 0.2), 0.5),
        ((1, 0, 0), (-0.6, 0.3, 0.0), 0.0),
        ((-1, 0, 0), (0.6, -0.2, -0.3), 0.0),
        ((0, 1, 0), (0.2, -0.8, 0.1), 0.3),
        ((0, -1, 0), (-0.3, 0.8, -0.2), -0.4),
        ((1, 1, 1), (-0.5, -0.6, -0.4), 1.0),
        ((-1, 1, -0.5), (0.5, -0.5, 0.4), 2.0),
        ((0.3, -1, 0.6), (0.1, 0.9, -0.5), -1.2),
        ((1, -1, -0.3), (-0.4, 0.5, 0.3), 0.7),
    ]
    ext = []
    for direction, offset, roll in setups:
        rot = angles_from_matrix(look_rotation(direction, roll_rad=roll))
        ext.append(np.concatenate([centre + np.array(offset), rot]))
    return np.array(ext)


def room_block(rng, n_points=140, noise_px=0.0, size=(4.0, 5.0, 3.0), params=TRUTH_PARAMS,
               model="equisolid", n_images=None):
    """The paper's room: targets on walls, ceiling and floor, fisheye stations inside."""
    camera = CameraConfig(*SENSOR[:2], SENSOR[2], model, 8.0)
    points = box_points(rng, n_points, size)
    exteriors = room_exteriors(size)[:n_images]
    return make_block(rng, points, exteriors, params, camera, noise_px)


def hall_block(rng, n_images=60, n_points=25000, n_observations=90000, noise_px=0.1):
    """A large block: points on the walls, floor and ceiling of a 40 x 30 x 10 m hall seen by
    60 stations; observations thinned at random to n_observations (at least 2 rays a point)."""
    size = (40.0, 30.0, 10.0)
    camera = CameraConfig(*SENSOR[:2], SENSOR[2], "equisolid", 8.0)
    points = box_points(rng, n_points, size)
    gx, gy = np.meshgrid(np.linspace(6, 34, 10), np.linspace(6, 24, 6))
    centres = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 5.0)], -1)[:n_images]
    dirs = rng.normal(size=(n_images, 3))
    exteriors = np.array([np.concatenate([c, angles_from_matrix(look_rotation(d))])
                          for c, d in zip(centres, dirs)])
    block = make_block(rng, points, exteriors, TRUTH_PARAMS, camera, 0.0)
    obs = block.observations
    pt = np.array([int(i[1:]) for i in obs.ids])
    # Keep two random rays of every point, then fill up to n_observations at random.
    order = rng.permutation(len(pt))
    order = order[np.argsort(pt[order], kind="stable")]  # grouped by point, random within
    first = np.zeros(len(pt), bool)
    _, idx, counts = np.unique(pt[order], return_index=True, return_counts=True)
    keep2 = idx[counts >= 2]
    first[order[keep2]] = True
    first[order[keep2 + 1]] = True
    rest = np.flatnonzero(~first & np.isin(pt, pt[first]))
    extra = max(0, n_observations - int(first.sum()))
    first[rng.choice(rest, size=min(extra, len(rest)), replace=False)] = True
    obs = obs.subset(first)
    noisy = Observations(obs.images, obs.ids, obs.uv_px + rng.normal(0, noise_px, obs.uv_px.shape),
                         obs.sigma_px, {})
    return Block(noisy, block.reference, exteriors, block.params, camera, block.image_names)


__all__ = ["Block", "TRUTH_PARAMS", "box_points", "hall_block", "look_rotation",
           "make_block", "room_block", "room_exteriors"]
