"""What the two OpenCV adapters share: planar views in, per-view poses out, and the
projections (rays, fitted data, held-out points) of a fitted peer model.

A peer lens is given as project_cv(points (N, 3) in the OpenCV camera frame) -> (uv, valid).
"""

import re

import cv2
import numpy as np

from bench.peers.result import Fit, rms_per_coordinate, to_opencv_frame
from bench.peers.scenario import NOMINAL_C_MM, board_coordinates
from pipeline.camera import image_centre_px

CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)


def opencv_inputs(views):
    """Object and image point lists as the OpenCV calibrators take them: (1, N, 3) / (1, N, 2)."""
    objects = [np.ascontiguousarray(v.board_xyz.reshape(1, -1, 3), np.float64) for v in views]
    images = [np.ascontiguousarray(v.uv_px.reshape(1, -1, 2), np.float64) for v in views]
    return objects, images


def intrinsic_guess(truth, focal_scale=1.0):
    """K from the nominal principal distance and the sensor centre: what a user knows."""
    f = focal_scale * NOMINAL_C_MM / truth.pixel_size_mm
    cu, cv = image_centre_px(truth.width_px, truth.height_px)
    return np.array([[f, 0.0, cu], [0.0, f, cv], [0.0, 0.0, 1.0]])


def _to_camera(board_xyz, rvec, tvec):
    rot, _ = cv2.Rodrigues(np.asarray(rvec, float).reshape(3))
    return board_xyz @ rot.T + np.asarray(tvec, float).reshape(1, 3)


def _view_lookup(views):
    return {(v.image, v.face): k for k, v in enumerate(views)}


def finish(method, scenario, views, poses, project_cv, wall_s, dropped, extra, max_rms_px=5.0):
    """A Fit from per-view poses {view index: (rvec, tvec)} and the fitted lens project_cv.

    Divergence (non-finite or a reprojection RMS above max_rms_px on data with 0.1 px noise)
    makes the fit a failure with that reason; its numbers are still reported.
    """
    residuals, n_used, invisible = [], 0, 0
    for k, (rvec, tvec) in poses.items():
        uv, valid = project_cv(_to_camera(views[k].board_xyz, rvec, tvec))
        residuals.append((uv - views[k].uv_px)[valid])
        n_used += len(uv)
        invisible += int((~valid).sum())
    rms = rms_per_coordinate(np.concatenate(residuals)) if residuals else float("nan")
    lookup = _view_lookup(views)

    def project_rays(rays):
        return project_cv(to_opencv_frame(rays))

    def project_held():
        n = len(scenario.held_image)
        uv, ok = np.zeros((n, 2)), np.zeros(n, bool)
        for m, (i, j) in enumerate(zip(scenario.held_image, scenario.held_point)):
            k = lookup.get((i, scenario.face[j]))
            if k is None or k not in poses:
                continue  # that face was no view of this image in the fit: nothing to predict
            xyz = board_coordinates(scenario.points[j][None], scenario.face[j])
            uv_m, ok_m = project_cv(_to_camera(xyz, *poses[k]))
            uv[m], ok[m] = uv_m[0], ok_m[0]
        return uv, ok

    ok = bool(np.isfinite(rms) and rms <= max_rms_px and invisible == 0)
    message = "" if ok else (f"diverged: reprojection RMS {rms:.3g} px" if invisible == 0 else
                             f"{invisible} fitted points end up behind the fitted camera")
    extra = dict(extra, views=f"{len(poses)}/{len(views)}")
    return Fit(method, ok, message, wall_s, rms, n_used, dropped, extra, project_rays,
               project_held)


def opencv_error(err):
    """A short form of a cv2.error: 'Function: code text'."""
    text = " ".join(str(err).split())
    code = re.search(r"\((-?\d+):([^)]*)\)", text)
    where = re.search(r"in function '(?:[^']*?\s)?(?:[\w:]+::)?(\w+)[('\s]", text)
    if code is None:
        return text[-120:]
    detail = text[code.end():].split(" in function")[0].strip()
    label = f"{where.group(1)}: " if where else ""
    return (label + code.group(2).strip() + (f" {detail}" if detail else ""))[:120]
