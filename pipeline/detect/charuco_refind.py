"""Model-guided re-finding of ChArUco corners (docs/charuco.md).

cv2.aruco places corners between markers by homographies, which fails where a fisheye bends
the board. Here every corner of the board is predicted through the camera model (nominal, or as
calibrated) and measured where it is predicted:

1. the board pose from the corners found so far: robust resection on unit rays
   (pipeline.orient.resection, valid past 90 degrees), camera fixed;
2. each corner not yet found that has a found corner within two squares is predicted, and
   the prediction is moved by the residual (found - predicted) that a plane over the board
   grid fitted to those neighbours gives there: the model's error is smooth, so measuring
   grows outwards ring by ring;
3. cornerSubPix in the linear green channel, in a window of half the projected distance to the
   corner's nearest marker corner, at least MIN_HALF_WINDOW px;
4. accepted only if it stayed within half the window of the prediction and the four squares
   around it show the checker (both white ones brighter than both black ones, contrast
   (W - B) / (W + B) at least MIN_CONTRAST, sampled half-way to the markers) and the four
   edges between them at mid-grey.

Repeated until a round adds nothing. Corners of cv2.aruco that the pose rejects (further than
the resection gate) are dropped.
"""

import numpy as np

from pipeline.detect.charuco import MAX_HALF_WINDOW, MIN_HALF_WINDOW, Corners, corner_std, subpix
from pipeline.detect.charuco_noise import noise_model
from pipeline.orient.resection import robust_resection

MIN_CONTRAST = 0.2
MAX_ROUNDS = 30
NEIGHBOURHOOD = 2      # squares (Chebyshev) within which found corners correct a prediction
GATE_FRACTION = 0.01   # resection gate: this fraction of the image diagonal, at least 5 px


def _bilinear(image, uv):
    h, w = image.shape
    u = np.clip(uv[..., 0], 0, w - 1.001)
    v = np.clip(uv[..., 1], 0, h - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    return (image[v0, u0] * (1 - fu) * (1 - fv) + image[v0, u0 + 1] * fu * (1 - fv)
            + image[v0 + 1, u0] * (1 - fu) * fv + image[v0 + 1, u0 + 1] * fu * fv)


def _project(camera, exterior_rot, exterior_centre, points):
    p_cam = (points - exterior_centre) @ exterior_rot
    return camera.project_px(p_cam)


def _geometry(board, camera, pose, numbers):
    """Predicted uv (K, 2), validity (K,), half windows (K,), and the four checker sample
    points (K, 4, 2) with which of them lie in black squares (K, 4)."""
    rot, centre = pose.rotation, pose.exterior[:3]
    corners = board.corners_m[numbers]
    uv, ok = _project(camera, rot, centre, corners)
    gap = (board.cfg.square_m - board.cfg.marker_m) / 2
    diag = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], float)
    sides = np.array([[-1, 0], [1, 0], [0, -1], [0, 1]], float)
    # The nearest marker corners are at (+/-gap, +/-gap) from the chessboard corner.
    marker = corners[:, None] + np.c_[gap * diag, np.zeros(4)][None]
    uv_m, ok_m = _project(camera, rot, centre, marker.reshape(-1, 3))
    dist = np.linalg.norm(uv_m.reshape(-1, 4, 2) - uv[:, None], axis=-1).min(axis=1)
    half = np.clip(np.floor(0.5 * dist), 0, MAX_HALF_WINDOW).astype(int)
    sample = corners[:, None] + np.c_[0.5 * gap * np.r_[diag, sides], np.zeros(8)][None]
    uv_s, ok_s = _project(camera, rot, centre, sample.reshape(-1, 3))
    ij = board.grid[numbers]
    # Square (i + a, j + b) with a, b in {0, 1} holds the sample (2a - 1, 2b - 1).
    black = board.black(ij[:, 0, None] + (diag[:, 0] > 0), ij[:, 1, None] + (diag[:, 1] > 0))
    ok &= ok_m.reshape(-1, 4).all(1) & ok_s.reshape(-1, 8).all(1) & (half >= MIN_HALF_WINDOW)
    return uv, ok, half, uv_s.reshape(-1, 8, 2) - uv[:, None], black


def _checker_ok(image, uv, offsets, black):
    """The saddle of a checker corner: both white squares brighter than both black ones with
    MIN_CONTRAST, and the four edges between them at mid-grey (within a quarter of the step),
    which a corner clipped by the image circle or a marker edge is not."""
    values = _bilinear(image, uv[:, None] + offsets)
    squares, edges = values[:, :4], values[:, 4:]
    dark = np.where(black, squares, -np.inf).max(axis=1)
    bright = np.where(black, np.inf, squares).min(axis=1)
    step = bright - dark
    mid = 0.5 * (np.where(black, squares, 0).sum(1) + np.where(black, 0, squares).sum(1)) / 2
    level = np.abs(edges - mid[:, None]).max(axis=1) <= 0.25 * step
    return (step > MIN_CONTRAST * (bright + dark)) & level


def _correction(board, found, resid, candidates):
    """The residual (found - predicted) expected at each candidate: a plane in the board grid
    fitted to the found corners within NEIGHBOURHOOD squares (it extrapolates the model
    error's growth towards the edge), their mean where they are collinear; and whether the
    candidate has any such neighbour."""
    offset = (board.grid[found][None] - board.grid[candidates][:, None]).astype(float)
    near = (np.abs(offset).max(axis=-1) <= NEIGHBOURHOOD).astype(float)  # (K, F)
    count = near.sum(1)
    mean = (near[..., None] * resid[None]).sum(1) / np.maximum(count, 1)[:, None]
    design = np.concatenate([np.ones(offset.shape[:2] + (1,)), offset], -1)  # (K, F, 3)
    normal = np.einsum("kf,kfa,kfb->kab", near, design, design)
    rhs = np.einsum("kf,kfa,fc->kac", near, design, resid)
    plane = (count >= 4) & (np.linalg.cond(normal) < 1e6)
    safe = np.where(plane[:, None, None], normal, np.eye(3))
    fitted = np.linalg.solve(safe, rhs)[:, 0]
    return np.where(plane[:, None], fitted, mean), count > 0


def _pose(board, camera, corners, rng):
    gate = max(5.0, GATE_FRACTION * np.hypot(camera.width_px, camera.height_px))
    return robust_resection(corners.uv_px, board.corners_m[corners.number], camera, rng=rng,
                            threshold_px=gate)


def refind(green, board, camera, corners, rng=None):
    """All corners of the board measurable through `camera` (a pipeline.camera.Camera),
    starting from `corners` (a Corners of cv2.aruco or an earlier re-finding). Returns
    (Corners, pose or None); with fewer than 4 start corners, the input unchanged."""
    rng = np.random.default_rng(0) if rng is None else rng
    if len(corners) < 4:
        return corners, None
    image = np.ascontiguousarray(green.data, np.float32)
    noise = noise_model(image)
    pose = _pose(board, camera, corners, rng)
    if not pose.ok:
        return corners, None
    corners = corners.subset(pose.inliers)
    for _ in range(MAX_ROUNDS):
        todo = np.setdiff1d(np.arange(board.n_corners), corners.number)
        if not len(todo) or len(corners) < 4:
            break
        pred_found, _ = _project(camera, pose.rotation, pose.exterior[:3],
                                 board.corners_m[corners.number])
        shift, has = _correction(board, corners.number, corners.uv_px - pred_found, todo)
        uv, ok, half, offsets, black = _geometry(board, camera, pose, todo)
        ok &= has
        if not ok.any():
            break
        todo, guess, half = todo[ok], uv[ok] + shift[ok], half[ok]
        offsets, black = offsets[ok], black[ok]
        q = subpix(image, guess, half)
        good = (np.linalg.norm(q - guess, axis=1) <= 0.5 * half) & camera.on_sensor(q)
        good &= _checker_ok(image, q, offsets, black)
        if not good.any():
            break
        std = corner_std(image, q[good], half[good], noise)
        keep = np.isfinite(std).all(1)
        number = np.r_[corners.number, todo[good][keep]]
        order = np.argsort(number)
        corners = Corners(number[order], np.r_[corners.uv_px, q[good][keep]][order],
                          np.r_[corners.std_px, std[keep]][order],
                          tuple(np.array(corners.source + ("model",) * int(keep.sum()))[order]),
                          corners.n_markers, corners.marker_corners)
        refreshed = _pose(board, camera, corners, rng)
        if refreshed.ok:
            pose = refreshed
    return corners, pose
