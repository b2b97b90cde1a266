"""ChArUco inner corners in the green channel (docs/charuco.md).

1. cv2.aruco.CharucoDetector on the 8-bit image (markers with coded.py's tuned parameters);
   it places the corners between decoded markers by local homographies and refines them.
2. Every corner is measured again by cv2.cornerSubPix in the linear green channel, in a window
   of half the image distance to the nearest marker corner (so no marker edge enters it).
3. Its precision (su, sv): the image noise of the image as a function of intensity
   (charuco_noise.py) propagated through cornerSubPix's equations (`corner_std`), and in
   quadrature MODEL_STD_PX_WINDOW / half window for the corner model's own error.

Model-guided re-finding (all corners of the board, to the edge of the image circle) is in
charuco_refind.py.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.detect.charuco_noise import noise_model
from pipeline.detect.coded import marker_parameters

SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
MIN_HALF_WINDOW = 2
MAX_HALF_WINDOW = 15
# What noise does not explain: cornerSubPix's straight-edge model against blurred, curved,
# foreshortened edges, larger in small windows: MODEL_STD_PX_WINDOW / half window (0.06 px at
# 2 px, 0.03 px at 4 px), the corner errors on renders (bench charuco), added in quadrature
# to the noise part.
MODEL_STD_PX_WINDOW = 0.12


@dataclass(frozen=True)
class Corners:
    """Measured corners of one image: corner numbers (K,), uv_px (K, 2), std_px (K, 2),
    source (K,) 'aruco' (found by cv2.aruco) or 'model' (predicted and re-found)."""

    number: np.ndarray
    uv_px: np.ndarray
    std_px: np.ndarray
    source: tuple
    n_markers: int = 0
    marker_corners: np.ndarray | None = None  # (M, 4, 2) px of the decoded markers

    def __len__(self):
        return len(self.number)

    def subset(self, keep):
        keep = np.asarray(keep, bool)
        return Corners(self.number[keep], self.uv_px[keep], self.std_px[keep],
                       tuple(s for s, k in zip(self.source, keep) if k), self.n_markers,
                       self.marker_corners)


def empty_corners(n_markers=0, marker_corners=None):
    return Corners(np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 2)), (), n_markers,
                   np.zeros((0, 4, 2)) if marker_corners is None else marker_corners)


def aruco_corners(green, board, min_marker_px):
    """Corners found by cv2.aruco's ChArUco detection alone (its own refinement), as
    (numbers (K,), uv (K, 2), marker corners (M, 4, 2))."""
    gray8 = green.encoded8()
    params = cv2.aruco.CharucoParameters()
    detector = cv2.aruco.CharucoDetector(board.cv_board, params,
                                         marker_parameters(gray8.shape, min_marker_px))
    corners, ids, markers, _ = detector.detectBoard(gray8)
    quads = np.asarray(markers, float).reshape(-1, 4, 2) if markers else np.zeros((0, 4, 2))
    if ids is None or corners is None or not len(ids):
        return np.zeros(0, int), np.zeros((0, 2)), quads
    return np.asarray(ids).ravel().astype(int), np.asarray(corners, float).reshape(-1, 2), quads


def half_windows_from_markers(uv, marker_corners):
    """Half window (px) per corner: half the distance to the nearest marker corner."""
    if not len(marker_corners):
        return np.full(len(uv), MIN_HALF_WINDOW)
    d = np.linalg.norm(uv[:, None] - marker_corners.reshape(1, -1, 2), axis=-1).min(axis=1)
    return np.clip(np.floor(0.5 * d), MIN_HALF_WINDOW, MAX_HALF_WINDOW).astype(int)


def subpix(image, uv, half_window):
    """cv2.cornerSubPix of float32 `image` at start points uv (K, 2) with per-corner half
    windows (K,) (one call per window size): (uv (K, 2), moved (K,)). cornerSubPix returns
    its start point unchanged when the corner left the window: moved is then False."""
    start = np.asarray(uv, np.float32).reshape(-1, 1, 2)
    out = start.copy()
    for w in np.unique(half_window):
        pick = np.flatnonzero(half_window == w)
        part = np.ascontiguousarray(out[pick])
        out[pick] = cv2.cornerSubPix(image, part, (int(w), int(w)), (-1, -1), SUBPIX_CRITERIA)
    moved = (out != start).any(axis=(1, 2))
    return out.reshape(-1, 2).astype(float), moved


def corner_std(image, uv, half_window, noise):
    """(K, 2) std of corners uv (K, 2) measured by cornerSubPix in windows of half size
    half_window (K,), for image noise var(I) = a I + b (noise = (a, b), charuco_noise.py).

    cornerSubPix solves N q = sum_i w_i g_i g_i^T p_i, N = sum_i w_i g_i g_i^T, with OpenCV's
    window weights w_i = exp(-|p_i - q0|^2 / half^2). A gradient error dg_i moves q by
    -N^-1 w_i g_i dg_i^T (q - p_i), so cov(q) = N^-1 [sum_i w_i^2 var(g_i) |q - p_i|^2 g_i
    g_i^T] N^-1, with var(g_i) of a central difference (I(x+1) - I(x-1)) / 2."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    if not len(uv):
        return np.zeros((0, 2))
    big = int(np.max(half_window))
    off = np.arange(-big, big + 1)
    oy, ox = np.meshgrid(off, off, indexing="ij")
    centre = np.rint(uv).astype(int)
    px = centre[:, None, None, 0] + ox  # (K, S, S)
    py = centre[:, None, None, 1] + oy
    h, w = image.shape
    inside = (px >= 1) & (px < w - 1) & (py >= 1) & (py < h - 1)
    half = np.asarray(half_window, float)[:, None, None]
    mask = inside & (np.maximum(np.abs(ox), np.abs(oy)) <= half)
    cx, cy = np.clip(px, 1, w - 2), np.clip(py, 1, h - 2)
    a, b = noise
    var_x = (a * (image[cy, cx + 1] + image[cy, cx - 1]) + 2 * b) / 4
    var_y = (a * (image[cy + 1, cx] + image[cy - 1, cx]) + 2 * b) / 4
    gx = (image[cy, cx + 1] - image[cy, cx - 1]) * 0.5
    gy = (image[cy + 1, cx] - image[cy - 1, cx]) * 0.5
    dx, dy = uv[:, 0, None, None] - px, uv[:, 1, None, None] - py
    weight = np.where(mask, np.exp(-(dx * dx + dy * dy) / half**2), 0.0)
    g = np.stack([gx, gy], -1)
    n = np.einsum("kij,kija,kijb->kab", weight, g, g)
    # d^T cov(g) d with cov(g) = diag(var_x, var_y): the noise of the gradient along d.
    spread = weight**2 * (var_x * dx * dx + var_y * dy * dy)
    m = np.einsum("kij,kija,kijb->kab", spread, g, g)
    with np.errstate(invalid="ignore"):
        det = np.linalg.det(n)
        ok = np.isfinite(det) & (det > 1e-12 * np.einsum("kaa->k", n) ** 2)
        n_inv = np.linalg.inv(np.where(ok[:, None, None], n, np.eye(2)))
        cov = n_inv @ m @ n_inv
        std = np.sqrt(np.stack([cov[:, 0, 0], cov[:, 1, 1]], -1))
    std = np.where(ok[:, None] & np.isfinite(std), std, np.inf)
    return np.hypot(std, MODEL_STD_PX_WINDOW / np.asarray(half_window, float)[:, None])


def detect_corners(green, board, min_marker_px):
    """Corners of one image by cv2.aruco, each re-measured in the linear green channel with
    its precision (module docstring)."""
    number, uv, quads = aruco_corners(green, board, min_marker_px)
    if not len(number):
        return empty_corners(len(quads), quads)
    half = half_windows_from_markers(uv, quads)
    image = np.ascontiguousarray(green.data, np.float32)
    uv, moved = subpix(image, uv, half)
    std = corner_std(image, uv, half, noise_model(image))
    ok = np.isfinite(std).all(1) & moved
    order = np.argsort(number[ok])
    return Corners(number[ok][order], uv[ok][order], std[ok][order],
                   ("aruco",) * int(ok.sum()), len(quads), quads)
