"""Diagnostic overlay of a ChArUco image: the markers read (blue), corners of cv2.aruco
(green) and corners re-found through the camera model (orange), each with its id."""

import cv2
import numpy as np

from pipeline.detect.imageio import linear_to_srgb8
from pipeline.detect.overlay import BLUE, GREEN, ORANGE

COLOURS = {"aruco": GREEN, "model": ORANGE}


def draw_corners(linear, corners, max_side=3000):
    """BGR uint8 overlay of a Corners (pipeline.detect.charuco) on the image."""
    img = cv2.cvtColor(linear_to_srgb8(linear), cv2.COLOR_GRAY2BGR)
    s = min(1.0, max_side / max(img.shape[:2]))
    if s < 1.0:
        img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
    for quad in corners.marker_corners if corners.marker_corners is not None else ():
        cv2.polylines(img, [np.round(quad * s).astype(np.int32)], True, BLUE, 1)
    for n, uv, source in zip(corners.number, corners.uv_px, corners.source):
        u, v = int(round(uv[0] * s)), int(round(uv[1] * s))
        colour = COLOURS[source]
        cv2.drawMarker(img, (u, v), colour, cv2.MARKER_CROSS, 7, 1)
        cv2.putText(img, f"c{n}", (u + 3, v - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.3, colour, 1)
    return img
