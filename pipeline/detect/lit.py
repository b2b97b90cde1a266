"""The lit part of an image: inside a fisheye lens's image circle, off the black of the
sensor around it, where a target can be seen whole.

At 1/4 scale the image is closed (grey-level dilate then erode) over a window wider than a
target, so that dark targets and black target squares count as lit, and thresholded at
`LIT_FRACTION` of a bright level of the image. Outside, candidates are skipped before any
per-candidate work (the sensor noise there once made thousands of them); a disc whose image
comes closer to the unlit part than its own radius plus a margin may be clipped by it and
is flagged instead of measured. An image without dark surround (a perspective camera, a
sheet filling the view) is lit everywhere.
"""

from dataclasses import dataclass

import cv2
import numpy as np

SCALE = 4
LIT_FRACTION = 0.1     # of the 90th percentile of the closed image
MARGIN_PX = 2.0 * SCALE  # the mask's granularity at 1/4 scale, and the edge blur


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

    def clipped(self, uv_px, semi_major_px):
        """True where a disc of `semi_major_px` at `uv_px` may reach the unlit part."""
        return self.distance_px(uv_px) < np.asarray(semi_major_px) + MARGIN_PX


def lit_region(image, feature_px):
    """LitRegion of a linear image; `feature_px` is the size of the largest dark feature
    that belongs to the scene (a target's black square, a dark dot)."""
    h, w = image.shape
    small = cv2.resize(image, (max(w // SCALE, 1), max(h // SCALE, 1)),
                       interpolation=cv2.INTER_AREA)
    k = int(np.ceil(feature_px / SCALE)) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    closed = cv2.morphologyEx(small, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE)
    lit = closed > LIT_FRACTION * float(np.percentile(closed, 90))
    if lit.all():
        return LitRegion(np.zeros((1, 1), np.float32), True)
    dist = cv2.distanceTransform(lit.astype(np.uint8), cv2.DIST_L2, 3)
    return LitRegion(dist, False)
