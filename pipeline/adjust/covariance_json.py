"""The covariance results.json keeps so `fisheye uncertainty` needs no rerun (docs/uncertainty.md).

One small matrix, a posteriori (scaled by s0^2), over the unknowns

    t_x, t_y, t_z  mean over the images of R_i^T dX0_i     (m, camera frame)
    r_x, r_y, r_z  mean over the images of the local rotation increments e_i (rad)
    camera parameters that were estimated, units of docs/conventions.md (mm, mm^-2, ...)

A point p fixed in the camera frame of every image (mrcal's "mean-pcam" idea: the point is tied
to the object through all the poses) moves by dp = -t + p x r to first order (R_i' = R_i exp(e_i),
x = R^T (X - X0)), so these 6 + k numbers are all the --distance case needs: the size is
independent of the number of images. With per-image interior orientation the camera parameters
are the means over the images (what interior.common reports), with their propagated covariance.
"""

import numpy as np

from pipeline.camera import PARAM_NAMES

POSE_LABELS = ("t_x", "t_y", "t_z", "r_x", "r_y", "r_z")


def summary_map(layout, rotation):
    """G (6 + k, n_reduced): the mean-pose and mean-camera unknowns as linear functions of
    the reduced unknowns (6 exterior per image, then the camera unknowns)."""
    n, offset = layout.n_images, 6 * layout.n_images
    names = [name for name in PARAM_NAMES if any(lab[0] == name for lab in layout.cam_labels)]
    g = np.zeros((6 + len(names), layout.n_reduced))
    for a in range(n):
        g[0:3, 6 * a:6 * a + 3] = rotation[a].T / n
        g[3:6, 6 * a + 3:6 * a + 6] = np.eye(3) / n
    for row, name in enumerate(names, start=6):
        cols = [offset + j for j, (lab, _) in enumerate(layout.cam_labels) if lab == name]
        g[row, cols] = 1.0 / len(cols)
    return g, names


def covariance_json(layout, rotation, cofactors, variance_factor):
    """{"labels", "matrix", "parameters"} for results.json; see the module docstring."""
    g, names = summary_map(layout, rotation)
    cov = variance_factor * (g @ cofactors @ g.T)
    cov = 0.5 * (cov + cov.T)
    return {"labels": [*POSE_LABELS, *names], "parameters": names,
            "matrix": [[float(x) for x in row] for row in cov],
            "units": "m, rad, parameter units of docs/conventions.md; a posteriori (s0^2 applied)",
            "pose": "mean over the images of R^T dX0 and of the local rotation increment"}
