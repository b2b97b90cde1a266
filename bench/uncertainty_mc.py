"""Monte Carlo check of the projection uncertainty (docs/uncertainty.md): one synthetic room
block adjusted under many noise seeds; the spread of the projection of fixed camera-frame rays
against the first-order prediction. Shared by bench_uncertainty and tests/quality."""

import dataclasses

import numpy as np

from pipeline.adjust import adjust
from pipeline.adjust.covariance_json import covariance_json
from pipeline.camera import Camera, angles_from_matrix, parameter_vector, rotation_matrix
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.quality.grid import pixel_grid
from pipeline.quality.uncertainty import projection_covariance, read_covariance
from tests.blocks import (
    TRUTH_PARAMS,
    box_points,
    look_rotation,
    make_block,
    room_exteriors,
)

SENSOR = (4500, 3000, 0.008)
# Principal distances that put the 190-degree field on the 3000-px sensor height.
C_MM = {"equisolid": 7.9983, "stereographic": 5.3, "equidistant": 7.9983}


def truth_params(model):
    return TRUTH_PARAMS.copy() if model == "equisolid" else \
        TRUTH_PARAMS + parameter_vector(c=C_MM[model] - TRUTH_PARAMS[0])


def block(model, field_deg, rng, noise_px=0.0, n_points=140, n_images=None, exteriors=None):
    """The room block (tests/blocks.py) observed up to field_deg / 2 incidence."""
    size = (4.0, 5.0, 3.0)
    camera = CameraConfig(*SENSOR[:2], SENSOR[2], model, round(C_MM[model]))
    points = box_points(np.random.default_rng(0), n_points, size)
    ext = room_exteriors(size)[:n_images] if exteriors is None else exteriors
    return make_block(rng, points, ext, truth_params(model), camera, noise_px,
                      max_incidence_deg=field_deg / 2)


def test_rays(model, n=25, min_radius_px=30.0, max_incidence_deg=85.0):
    """Rays of grid pixels from min_radius_px off the principal point to max_incidence_deg."""
    camera = Camera(model, *SENSOR, truth_params(model))
    grid = pixel_grid(camera, n, max_incidence_deg)
    centre = camera.mm_to_px(camera.params[1:3])
    far = np.linalg.norm(grid.uv - centre, axis=-1) >= min_radius_px
    return camera, grid.uv[far], grid.rays[far]


@dataclasses.dataclass(frozen=True)
class MonteCarlo:
    uv: np.ndarray             # (M, 2) grid pixels (truth camera)
    incidence_deg: np.ndarray  # (M,)
    projections: np.ndarray    # (seeds, M, 2) each solution's projection of the fixed rays
    predicted: np.ndarray      # (seeds, M, 2, 2) each solution's predicted covariance

    def first(self, seeds):
        """The same Monte Carlo over its first `seeds` seeds only."""
        return dataclasses.replace(self, projections=self.projections[:seeds],
                                   predicted=self.predicted[:seeds])

    @property
    def spread_px(self):
        """(M,) sqrt(trace) of the sample covariance of the projections over the seeds."""
        return np.sqrt(self.projections.var(axis=0, ddof=1).sum(-1))

    @property
    def predicted_px(self):
        """(M,) sqrt(trace) of the mean predicted covariance."""
        return np.sqrt(np.einsum("...ii->...", self.predicted.mean(axis=0)))

    @property
    def ratio(self):
        return self.spread_px / self.predicted_px


def _moved(points_cam, result, b):
    """mrcal's mean-pcam: camera-frame points tied to the object through the true poses of
    every image, brought back through the solution's poses and averaged over the images."""
    rot_true = rotation_matrix(b.exteriors[:, 3:])
    index = [b.image_names.index(name) for name in result.layout.images]
    world = b.exteriors[index, None, :3] + points_cam @ np.swapaxes(rot_true[index], 1, 2)
    local = np.einsum("nji,nmj->nmi", result.state.rotation,
                      world - result.state.centre[:, None, :])
    return local.mean(axis=0)


def monte_carlo(model, field_deg, seeds=50, noise_px=0.1, n=25, n_points=140, distance_m=None):
    """Adjust `seeds` noisy copies of one block; project the fixed rays (or their points at
    distance_m, moved by the poses as mrcal does) with each solution."""
    truth, uv, rays = test_rays(model, n)
    settings = AdjustmentConfig(sigma_px=noise_px, outlier_rejection=False)
    projections, predicted = [], []
    for seed in range(seeds):
        b = block(model, field_deg, np.random.default_rng(1000 + seed), noise_px, n_points)
        result = adjust(b.observations, b.reference, b.camera, settings)
        camera = dataclasses.replace(truth, params=result.camera_params(b.image_names[0]))
        cov = read_covariance(covariance_json(result.layout, result.state.rotation,
                                              result.cov.m, result.cov.variance_factor))
        points = rays if distance_m is None else _moved(distance_m * rays, result, b)
        projections.append(camera.project_px(points)[0])
        predicted.append(projection_covariance(camera, cov, rays, distance_m))
    alpha = np.degrees(np.arccos(np.clip(-rays[:, 2], -1, 1)))
    return MonteCarlo(uv, alpha, np.array(projections), np.array(predicted))


def pose_rotation(cameras_a, cameras_b):
    """Rotation camera A frame -> camera B frame from two adjustments of one block: the
    chordal mean over the images of R_B,i^T R_A,i (independent of `fisheye diff`'s fit)."""
    total = sum(rotation_matrix(cameras_b.exterior[n][3:]).T
                @ rotation_matrix(cameras_a.exterior[n][3:]) for n in cameras_a.exterior)
    u, _, vt = np.linalg.svd(total)
    return u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt


def direct_ray_grid_rms(camera_a, camera_b, rotation, field_deg, step_deg=1.0):
    """RMS pixel difference of a polar ray grid (regular in incidence and azimuth, weighted by
    incidence ~ the pixel area a ray stands for) projected by A and, turned, by B."""
    alpha, azimuth = np.meshgrid(np.radians(np.arange(0.0, field_deg + 1e-9, step_deg)),
                                 np.radians(np.arange(0.0, 360.0, step_deg)))
    rays = np.stack([np.sin(alpha) * np.cos(azimuth), np.sin(alpha) * np.sin(azimuth),
                     -np.cos(alpha)], axis=-1).reshape(-1, 3)
    qa, ok_a = camera_a.project_px(rays)
    qb, ok_b = camera_b.project_px(rays @ rotation.T)
    ok = ok_a & ok_b
    w = alpha.ravel()[ok]
    d2 = np.sum((qa[ok] - qb[ok]) ** 2, axis=-1)
    return float(np.sqrt(np.sum(w * d2) / np.sum(w)))


def wall_block(rng, edge_images, noise_px=0.1, model="equisolid"):
    """A target field on one wall (X = 0) photographed face-on from six stations (targets up
    to ~60 deg off the axis), plus, with edge_images, four stations turned away from the wall
    so its targets fall near the edge of the field (70-95 deg): the planning case of
    docs/uncertainty.md."""
    y, z = np.meshgrid(np.linspace(0.3, 4.7, 15), np.linspace(0.3, 2.7, 9))
    points = np.stack([np.zeros(y.size), y.ravel(), z.ravel()], axis=-1)
    points += rng.normal(0.0, 0.01, points.shape) * [0.0, 1.0, 1.0]
    face = [((-1, 0, 0), (1.8, 2.5, 1.5), 0.0), ((-1, 0.3, 0), (2.2, 1.5, 1.3), 1.2),
            ((-1, -0.3, 0.1), (2.0, 3.5, 1.6), -0.8), ((-1, 0, -0.3), (2.5, 2.0, 2.0), 2.5),
            ((-1, 0.1, 0.3), (1.6, 3.0, 1.0), -2.0), ((-1, -0.2, -0.2), (2.4, 2.8, 1.8), 0.5)]
    edge = [((0, 1, 0), (1.0, 0.5, 1.5), 0.3), ((0, -1, 0), (1.0, 4.5, 1.5), -0.6),
            ((0.3, 0, 1), (0.9, 2.5, 0.4), 1.0), ((0.3, 0, -1), (0.9, 2.5, 2.6), 2.0)]
    setups = face + (edge if edge_images else [])
    ext = np.array([np.concatenate([np.array(c, float), angles_from_matrix(
        look_rotation(d, roll_rad=roll))]) for d, c, roll in setups])
    camera = CameraConfig(*SENSOR[:2], SENSOR[2], model, round(C_MM[model]))
    return make_block(rng, points, ext, truth_params(model), camera, noise_px,
                      max_incidence_deg=95.0)
