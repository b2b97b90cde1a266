"""The lit part of an image: inside a fisheye lens's image circle, off the black of the
sensor around it, where a target can be seen whole.

At 1/4 scale the image is closed (grey-level dilate then erode) over a window wider than a
target, so that dark targets and black target squares count as lit, and thresholded at
`LIT_FRACTION` of a bright level of the image. Outside, candidates are skipped before any
per-candidate work (the sensor noise there once made thousands of them); a disc whose rim,
grown by MARGIN_PX, reaches into the unlit part may be clipped by it and is flagged instead
of measured (whole discs within a few px of the image circle are flagged too). An image
without dark surround (a perspective camera, a sheet filling the view) is lit everywhere.
"""

from dataclasses import dataclass

import cv2
import numpy as np

SCALE = 4
LIT_FRACTION = 0.1     # of the 90th percentile of the closed image
MARGIN_PX = 4.0  # beyond the disc's edge: its blur and the 1/4-scale cells' averaging
RIM_POINTS = 24


@dataclass(frozen=True)
class LitRegion:
    """Distance (px, full scale) of each 1/4-scale cell to the nearest unlit cell."""

    distance_small: np.ndarray
    everywhere: bool

    def distance_px(self, uv_px):
        """Distance (px) from points (N, 2) to the unlit part (inf where all is lit)."""
        uv = np.asarray(uv_px, float).reshape(-1, 2)
        if self.everywhere:
            return np.full(len(uv), np.inf)
        h, w = self.distance_small.shape
        col = np.clip((uv[:, 0] / SCALE).astype(int), 0, w - 1)
        row = np.clip((uv[:, 1] / SCALE).astype(int), 0, h - 1)
        return self.distance_small[row, col] * SCALE

    def blank_unlit(self, image8):
        """A copy of an 8-bit image with the unlit part set to 0: the sensor noise there
        would give ArUco thousands of contours to test."""
        if self.everywhere:
            return image8
        h, w = image8.shape
        unlit = cv2.resize((self.distance_small == 0).astype(np.uint8), (w, h),
                           interpolation=cv2.INTER_NEAREST)
        out = image8.copy()
        out[unlit.view(bool)] = 0
        return out

    def clipped(self, centre_px, shape):
        """True if the disc p^T A p = 1 at `centre_px`, its rim grown by MARGIN_PX, reaches
        an unlit 1/4-scale cell: it may be clipped by the image circle."""
        if self.everywhere:
            return False
        return bool(np.any(self.distance_px(centre_px + _rim(shape, MARGIN_PX)) == 0))


def _rim(shape, margin_px):
    """RIM_POINTS points (N, 2), relative to the centre, of the ellipse p^T A p = 1 pushed
    out by `margin_px`."""
    t = np.linspace(0.0, 2 * np.pi, RIM_POINTS, endpoint=False)
    root = np.linalg.cholesky(shape)  # A = L L^T: the rim is L^-T (cos t, sin t)
    rim = np.linalg.solve(root.T, np.stack([np.cos(t), np.sin(t)]))
    return (rim * (1.0 + margin_px / np.linalg.norm(rim, axis=0))).T


def lit_region(image, feature_px):
    """LitRegion of a linear image; `feature_px` is the size of the largest dark feature
    that belongs to the scene (a target's black square, a dark dot)."""
    h, w = image.shape
    small = cv2.resize(image, (max(w // SCALE, 1), max(h // SCALE, 1)),
                       interpolation=cv2.INTER_AREA)
    k = int(np.ceil(feature_px / SCALE)) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    # OpenCV's default border leaves the outside of the image out of both passes.
    closed = cv2.morphologyEx(small, cv2.MORPH_CLOSE, kernel)
    lit = closed > LIT_FRACTION * float(np.percentile(closed, 90))
    if lit.all():
        return LitRegion(np.zeros((1, 1), np.float32), True)
    dist = cv2.distanceTransform(lit.astype(np.uint8), cv2.DIST_L2, 3)
    return LitRegion(dist, False)
