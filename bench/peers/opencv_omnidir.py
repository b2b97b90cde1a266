"""cv2.omnidir.calibrate (Mei's unified model: the unit-sphere point is projected from a centre
shifted by xi, then radial-tangential distortion k1, k2, p1, p2) on the room's planar views.

The model can image rays beyond 90 degrees where xi > 1. It picks its own subset of views
(those its initialisation accepts; `idx`), which is reported.
"""

import cv2
import numpy as np

from bench.peers.planar import CRITERIA, finish, intrinsic_guess, opencv_error, opencv_inputs
from bench.peers.result import REPEATS, failed, timed
from bench.peers.scenario import planar_views

METHOD = "cv2.omnidir"
FLAGS = cv2.omnidir.CALIB_FIX_SKEW


def mei_valid(points, xi):
    """Where the Mei projection is defined and one-to-one: cos(alpha) > -min(xi, 1/xi)
    (the denominator z_s + xi stays positive and the radius still grows with alpha)."""
    unit = points / np.linalg.norm(points, axis=-1, keepdims=True)
    return unit[:, 2] > -min(xi, 1.0 / xi) if xi > 0 else unit[:, 2] > 0


def lens(K, xi, D):
    """project_cv for fitted K, xi, D: cv2.omnidir.projectPoints with a zero pose."""
    zero = np.zeros((1, 3))
    xi = float(np.ravel(xi)[0])

    def project_cv(points):
        points = np.asarray(points, float).reshape(-1, 3)
        valid = mei_valid(points, xi)
        safe = np.where(valid[:, None], points, [0.0, 0.0, 1.0])
        uv, _ = cv2.omnidir.projectPoints(safe.reshape(1, -1, 3), zero, zero, K, xi, D)
        return uv.reshape(-1, 2), valid
    return project_cv


def fit(scenario, repeats=REPEATS, flags=FLAGS):
    views, dropped = planar_views(scenario)
    if not views:
        return failed(METHOD, "no planar view with enough points", dropped=dropped)
    objects, images = opencv_inputs(views)
    size = (scenario.truth.width_px, scenario.truth.height_px)
    # Only read with CALIB_USE_GUESS; omnidir starts from its own planar initialisation.
    k0 = intrinsic_guess(scenario.truth, focal_scale=2.0)

    def call():
        return cv2.omnidir.calibrate(objects, images, size, k0.copy(), np.ones((1, 1)),
                                     np.zeros((1, 4)), flags, CRITERIA)
    try:
        (rms, K, xi, D, rvecs, tvecs, idx), wall = timed(call, repeats)
    except cv2.error as err:
        return failed(METHOD, f"cv2.error: {opencv_error(err)}", dropped=dropped)
    used = np.ravel(idx).astype(int) if idx is not None else np.zeros(0, int)
    if len(used) == 0:
        return failed(METHOD, "initialisation accepted no view", dropped=dropped)
    poses = {int(k): (r, t) for k, r, t in zip(used, rvecs, tvecs)}
    skipped = sum(len(views[k].points) for k in range(len(views)) if k not in poses)
    dropped = dict(dropped, **{"views it rejected": skipped})
    extra = {"opencv_rms": float(rms), "K": K.tolist(), "xi": float(np.ravel(xi)[0]),
             "D": np.ravel(D).tolist()}
    return finish(METHOD, scenario, views, poses, lens(K, xi, D), wall, dropped, extra)
