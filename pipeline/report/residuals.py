"""Image residuals of an adjustment recomputed from results.json and the observations.

Independent of the adjustment's internals: every used observation is reprojected through the
estimated camera and orientation, so a report can be made from the files alone.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import incidence_angle, project
from pipeline.report import results_view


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


def compute_residuals(results, observations):
    """Residuals of the observations the adjustment used (not removed as outliers)."""
    known, p_cam, params = results_view.observation_rays(results, observations)
    obs = observations.subset(known)
    removed = {(o["image"], o["id"]) for o in results.get("outliers", [])}
    used = np.array([pair not in removed for pair in zip(obs.images, obs.ids)], dtype=bool)
    obs, p_cam, params = obs.subset(used), p_cam[used], params[used]
    cam = results_view.camera(results)
    computed = cam.mm_to_px(project(cam.model, p_cam, params)[0])
    centre = np.array([(cam.width_px - 1) / 2, (cam.height_px - 1) / 2])
    offset = obs.uv_px - centre
    azimuth = np.degrees(np.arctan2(-offset[:, 1], offset[:, 0])) % 360.0
    return Residuals(np.array(obs.images, dtype=object), np.array(obs.ids, dtype=object),
                     obs.uv_px, obs.uv_px - computed, np.degrees(incidence_angle(p_cam)),
                     azimuth)
