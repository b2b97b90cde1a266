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
   corner's nearest marker corner, at least MIN_HALF_WINDOW px (a corner nearer than
   MIN_MARKER_GAP_PX to a marker corner is not measured);
4. accepted only if it stayed within half the window of the prediction and the four squares
   around it show the checker (both white ones brighter than both black ones, contrast
   (W - B) / (W + B) at least MIN_CONTRAST, sampled half-way to the markers), the four
   edges between them at mid-grey, and no pixel of the window below a quarter of the black
   squares' level less 5 noise sigmas (the window would reach past the image circle).

Repeated until a round adds nothing. The start corners (cv2.aruco's) are first measured again
the same way at their own positions: those the pose rejects (further than the resection gate)
or that fail the tests are dropped.
"""

import numpy as np

from pipeline.detect.charuco import MAX_HALF_WINDOW, MIN_HALF_WINDOW, Corners, corner_std, subpix
from pipeline.detect.charuco_noise import noise_model
from pipeline.orient.resection import robust_resection

MIN_CONTRAST = 0.2
CLIP_FRACTION = 0.25
MIN_MARKER_GAP_PX = 3.0  # corner to its nearest marker corner: nearer, it is not measured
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
    half = np.clip(np.floor(0.5 * dist), MIN_HALF_WINDOW, MAX_HALF_WINDOW).astype(int)
    sample = corners[:, None] + np.c_[0.5 * gap * np.r_[diag, sides], np.zeros(8)][None]
    uv_s, ok_s = _project(camera, rot, centre, sample.reshape(-1, 3))
    ij = board.grid[numbers]
    # Square (i + a, j + b) with a, b in {0, 1} holds the sample (2a - 1, 2b - 1).
    black = board.black(ij[:, 0, None] + (diag[:, 0] > 0), ij[:, 1, None] + (diag[:, 1] > 0))
    ok &= ok_m.reshape(-1, 4).all(1) & ok_s.reshape(-1, 8).all(1) & (dist >= MIN_MARKER_GAP_PX)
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


def _unclipped(image, uv, half, offsets, black, noise):
    """No pixel of the window below CLIP_FRACTION of the corner's black squares less 5 noise
    sigmas: the window does not reach past the image circle or into a shadow. (The black
    samples are blurred towards white in small windows: hence a fraction well below 1.)"""
    values = _bilinear(image, uv[:, None] + offsets[:, :4])
    dark = np.where(black, values, np.inf).min(axis=1)
    big = int(half.max())
    oy, ox = np.mgrid[-big:big + 1, -big:big + 1]
    inside = np.maximum(np.abs(ox), np.abs(oy)) <= half[:, None, None]
    h, w = image.shape
    px = np.clip(np.rint(uv[:, 0, None, None]).astype(int) + ox, 0, w - 1)
    py = np.clip(np.rint(uv[:, 1, None, None]).astype(int) + oy, 0, h - 1)
    lowest = np.where(inside, image[py, px], np.inf).min(axis=(1, 2))
    sigma = np.sqrt(noise[0] * np.maximum(dark, 0) + noise[1])
    return lowest >= CLIP_FRACTION * dark - 5 * sigma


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


def _measure(image, noise, board, camera, pose, numbers, guess_shift):
    """(numbers, uv, std) of the corners `numbers` measured at their predictions moved by
    guess_shift (K, 2), those that pass the tests of the module docstring."""
    uv, ok, half, offsets, black = _geometry(board, camera, pose, numbers)
    guess = uv + guess_shift
    h, w = image.shape
    ok &= (guess >= half[:, None] + 1).all(1) & (guess[:, 0] < w - half - 2) & \
        (guess[:, 1] < h - half - 2)  # the whole window inside the image
    numbers, guess, half, offsets, black = (a[ok] for a in (numbers, guess, half, offsets,
                                                            black))
    if not len(numbers):
        return numbers, np.zeros((0, 2)), np.zeros((0, 2))
    q, moved = subpix(image, guess, half)
    good = moved & (np.linalg.norm(q - guess, axis=1) <= 0.5 * half)
    good &= _checker_ok(image, q, offsets, black) & _unclipped(image, q, half, offsets, black,
                                                                noise)
    std = corner_std(image, q[good], half[good], noise)
    keep = np.isfinite(std).all(1)
    return numbers[good][keep], q[good][keep], std[keep]


def _merge(corners, numbers, uv, std, source):
    number = np.r_[corners.number, numbers]
    order = np.argsort(number)
    sources = np.array(corners.source + (source,) * len(numbers), dtype=object)
    return Corners(number[order], np.r_[corners.uv_px, uv][order],
                   np.r_[corners.std_px, std][order], tuple(sources[order]),
                   corners.n_markers, corners.marker_corners)


def _verified(image, noise, board, camera, pose, corners):
    """The start corners measured again where they are, in the model's window and with the
    checker test: those cv2.aruco misplaced drop out."""
    numbers, uv, std = _measure(image, noise, board, camera, pose, corners.number,
                                corners.uv_px - _project(camera, pose.rotation, pose.exterior[:3],
                                                         board.corners_m[corners.number])[0])
    keep = np.isin(corners.number, numbers)
    out = corners.subset(keep)
    return Corners(out.number, uv, std, out.source, out.n_markers, out.marker_corners)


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
    corners = _verified(image, noise, board, camera, pose, corners.subset(pose.inliers))
    for _ in range(MAX_ROUNDS):
        todo = np.setdiff1d(np.arange(board.n_corners), corners.number)
        if not len(todo) or len(corners) < 4:
            break
        pred_found, _ = _project(camera, pose.rotation, pose.exterior[:3],
                                 board.corners_m[corners.number])
        shift, has = _correction(board, corners.number, corners.uv_px - pred_found, todo)
        numbers, uv, std = _measure(image, noise, board, camera, pose, todo[has], shift[has])
        if not len(numbers):
            break
        corners = _merge(corners, numbers, uv, std, "model")
        refreshed = _pose(board, camera, corners, rng)
        if refreshed.ok:
            pose = refreshed
    return corners, pose
