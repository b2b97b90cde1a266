"""Image residuals of an adjustment, with the incidence angle and azimuth of each point.

The adjustment's own residuals when the Results hold them (a run); otherwise, for a
results.json read from disk, every used observation is reprojected through the estimated
camera and orientation, so a report can be made from the files alone.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import image_centre_px, incidence_angle, project
from pipeline.io import Observations


@dataclass(frozen=True)
class Residuals:
    images: np.ndarray        # (N,) image names
    ids: np.ndarray           # (N,) point ids
    uv_px: np.ndarray         # (N, 2) measured
    residual_px: np.ndarray   # (N, 2) measured - computed
    incidence_deg: np.ndarray
    azimuth_deg: np.ndarray   # of the image point about the principal point, 0 = +x', ccw

    def rms_px(self):
        if not len(self.ids):
            return 0.0
        return float(np.sqrt(np.mean(np.sum(self.residual_px**2, axis=1))))


def _used_observations(results, observations):
    """(observations, camera-frame points) the adjustment used: known, not removed."""
    known, p_cam, _ = results.observation_rays(observations)
    obs = observations.subset(known)
    removed = results.removed()
    used = np.array([pair not in removed for pair in zip(obs.images, obs.ids)], dtype=bool)
    return obs.subset(used), p_cam[used]


def _reprojected(results, obs, p_cam):
    """measured - computed image points, reprojected through the results."""
    _, _, params = results.observation_rays(obs)
    cam = results.camera_model()
    return obs.uv_px - cam.mm_to_px(project(cam.model, p_cam, params)[0])


def compute_residuals(results, observations):
    """Residuals of the observations the adjustment used (not removed as outliers).

    A Results from the adjustment carries its residual table: used as it is. One read from
    results.json does not: the observations are reprojected.
    """
    table = results.residual_table
    if table is not None:
        obs = Observations(table.images, table.ids, table.uv_px,
                           np.full(table.uv_px.shape, np.nan), {})
        _, p_cam, _ = results.observation_rays(obs)
        residual = table.residual_px
    else:
        obs, p_cam = _used_observations(results, observations)
        residual = _reprojected(results, obs, p_cam)
    s = results.camera
    offset = obs.uv_px - image_centre_px(s.width_px, s.height_px)
    azimuth = np.degrees(np.arctan2(-offset[:, 1], offset[:, 0])) % 360.0
    return Residuals(np.array(obs.images, dtype=object), np.array(obs.ids, dtype=object),
                     obs.uv_px, residual, np.degrees(incidence_angle(p_cam)), azimuth)
