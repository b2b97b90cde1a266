"""Image residuals of an adjustment recomputed from results.json and the observations.

Independent of the adjustment's internals: every used observation is reprojected through the
estimated camera and orientation, so a report can be made from the files alone.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import incidence_angle, object_to_camera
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
    removed = {(o["image"], o["id"]) for o in results.get("outliers", [])}
    pids, xyz, _, _ = results_view.points(results)
    index = {pid: i for i, pid in enumerate(pids)}
    keep = np.array([
        img in results["images"] and pid in index and (img, pid) not in removed
        for img, pid in zip(observations.images, observations.ids)
    ], dtype=bool)
    obs = observations.subset(keep)
    images = np.array(obs.images, dtype=object)
    n = len(obs)
    computed = np.zeros((n, 2))
    incidence = np.zeros(n)
    point_idx = np.array([index[pid] for pid in obs.ids], dtype=int)
    for name in dict.fromkeys(obs.images):
        sel = images == name
        cam = results_view.camera(results, name)
        p_cam = object_to_camera(xyz[point_idx[sel]], results_view.exterior(results, name))
        computed[sel] = cam.mm_to_px(cam.project_mm(p_cam)[0])
        incidence[sel] = np.degrees(incidence_angle(p_cam))
    info = results["camera"]
    centre = np.array([(info["width_px"] - 1) / 2, (info["height_px"] - 1) / 2])
    offset = obs.uv_px - centre
    azimuth = np.degrees(np.arctan2(-offset[:, 1], offset[:, 0])) % 360.0
    return Residuals(images, np.array(obs.ids, dtype=object), obs.uv_px, obs.uv_px - computed,
                     incidence, azimuth)
