"""cv2.fisheye.calibrate (Kannala-Brandt, theta_d = theta (1 + k1 theta^2 + ... k4 theta^8))
on the room cut into planar views.

Its projection starts from x/z, y/z: a ray at 90 degrees or more has no image in this model.
Such observations are left out of the fit (counted), and such grid rays count as failures.
"""

import cv2
import numpy as np

from bench.peers.planar import finish, intrinsic_guess, opencv_error, opencv_inputs
from bench.peers.result import REPEATS, failed, timed
from bench.peers.scenario import planar_views

METHOD = "cv2.fisheye"
FLAGS = (cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
         | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS)
# Rays a hair below 90 degrees already have x/z of several hundred. Where calibrate throws
# (its homography start, InitExtrinsics, fails on such views), a user lowers the limit and
# retries: we do the same, and report the limit that worked and the errors on the way.
INCIDENCE_LIMITS_DEG = (89.5, 85.0, 80.0, 75.0, 70.0, 60.0)


def lens(K, D):
    """project_cv for fitted K, D: cv2.fisheye.projectPoints with a zero pose."""
    zero = np.zeros((3, 1))

    def project_cv(points):
        points = np.asarray(points, float).reshape(-1, 3)
        valid = points[:, 2] > 0
        safe = np.where(valid[:, None], points, [0.0, 0.0, 1.0])
        uv, _ = cv2.fisheye.projectPoints(safe.reshape(1, -1, 3), zero, zero, K, D)
        return uv.reshape(-1, 2), valid
    return project_cv


def calibrate_call(scenario, max_incidence_deg, flags=FLAGS):
    """(zero-argument cv2.fisheye.calibrate call on the views below max_incidence_deg, views,
    dropped)."""
    views, dropped = planar_views(scenario, max_incidence_deg=max_incidence_deg)
    objects, images = opencv_inputs(views)
    size = (scenario.truth.width_px, scenario.truth.height_px)
    k0 = intrinsic_guess(scenario.truth)

    def call():
        # OpenCV's default termination (100 iterations, eps DBL_EPSILON): what a user runs;
        # a tighter criterion only adds iterations at the same accuracy.
        return cv2.fisheye.calibrate(objects, images, size, k0.copy(), np.zeros((4, 1)),
                                     flags=flags)
    return call, views, dropped


def calibrate(scenario, max_incidence_deg, repeats, flags):
    """One cv2.fisheye.calibrate on the views below max_incidence_deg: (outputs, wall, views,
    dropped); raises cv2.error as OpenCV does."""
    call, views, dropped = calibrate_call(scenario, max_incidence_deg, flags)
    outputs, wall = timed(call, repeats)
    return outputs, wall, views, dropped


def fit(scenario, repeats=REPEATS, flags=FLAGS, limits=INCIDENCE_LIMITS_DEG):
    errors = []
    for limit in limits:
        try:
            (rms, K, D, rvecs, tvecs), wall, views, dropped = calibrate(
                scenario, limit, repeats, flags)
        except cv2.error as err:
            errors.append(f"{limit:g} deg: {opencv_error(err)}")
            continue
        poses = dict(enumerate(zip(rvecs, tvecs)))
        extra = {"opencv_rms": float(rms), "K": K.tolist(), "D": D.ravel().tolist(),
                 "max_incidence_deg": limit, "errors": errors}
        return finish(METHOD, scenario, views, poses, lens(K, D), wall, dropped, extra)
    return failed(METHOD, "; ".join(errors), extra={"errors": errors})
