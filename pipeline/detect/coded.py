"""Coded targets: ArUco markers (cv2.aruco) and the disc each one belongs to (docs/conventions.md).

OpenCV's default DetectorParameters drop markers under ~35 px because minMarkerPerimeterRate
is relative to the image size; `marker_parameters` sets it from a minimum side in pixels and
loosens the polygon test for small, fisheye-bent markers. The marker's four corners give a
local homography from the target frame (units of d, v up) to the image; the disc centre
(0, 0) of that frame is where the marker's disc must be.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.errors import ConfigError


@dataclass(frozen=True)
class Marker:
    """A decoded marker: id, corners (4, 2) px in ArUco order, homography local -> px."""

    marker_id: int
    corners: np.ndarray
    homography: np.ndarray
    px_per_d: float

    def to_local(self, uv_px):
        p = np.c_[uv_px, np.ones(len(uv_px))] @ np.linalg.inv(self.homography).T
        return p[:, :2] / p[:, 2:]

    def disc_prediction(self):
        """Predicted disc centre (px) and disc shape A (p^T A p = 1) from the homography."""
        h = self.homography
        w = h[2, 2]
        centre = h[:2, 2] / w
        # d(px)/d(local) at the origin; the disc is the local circle of radius 0.5.
        jac = (h[:2, :2] - np.outer(centre, h[2, :2])) / w
        jinv = np.linalg.inv(jac)
        return centre, jinv.T @ jinv * 4.0



def get_dictionary(name):
    if not hasattr(cv2.aruco, name):
        raise ConfigError(f"targets.dictionary: {name!r} is not a cv2.aruco dictionary "
                          f"(e.g. DICT_4X4_250)")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def marker_parameters(image_shape, min_marker_px):
    """DetectorParameters tuned for markers down to `min_marker_px` side."""
    p = cv2.aruco.DetectorParameters()
    p.minMarkerPerimeterRate = 4.0 * min_marker_px / max(image_shape)
    p.maxMarkerPerimeterRate = 4.0
    p.polygonalApproxAccuracyRate = 0.06
    p.minCornerDistanceRate = 0.05
    p.minDistanceToBorder = 1
    p.minMarkerDistanceRate = 0.02
    p.adaptiveThreshWinSizeMin = 5
    p.adaptiveThreshWinSizeMax = 25
    p.adaptiveThreshWinSizeStep = 10
    p.perspectiveRemovePixelPerCell = 6
    p.perspectiveRemoveIgnoredMarginPerCell = 0.2
    # Fewer corrected bits: misreads rise steeply with correction on small markers.
    p.errorCorrectionRate = 0.4
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    return p


def marker_corners_local(side, offset):
    """Local (d units, v up) coordinates of ArUco corners TL, TR, BR, BL of the marker."""
    half = side / 2.0
    return np.array([[-half, -offset + half], [half, -offset + half],
                     [half, -offset - half], [-half, -offset - half]], dtype=np.float64)


def detect_markers(gray8, dictionary, min_marker_px, side, offset):
    """Markers in an 8-bit (sRGB-encoded) image, and rejected quads (ArUco's own)."""
    detector = cv2.aruco.ArucoDetector(dictionary, marker_parameters(gray8.shape, min_marker_px))
    corners, ids, rejected = detector.detectMarkers(gray8)
    local = marker_corners_local(side, offset).astype(np.float32)
    markers = []
    for quad, marker_id in zip(corners, [] if ids is None else ids.ravel()):
        quad = quad.reshape(4, 2).astype(np.float64)
        h = cv2.getPerspectiveTransform(local, quad.astype(np.float32))
        side_px = np.linalg.norm(np.roll(quad, -1, axis=0) - quad, axis=1).mean()
        markers.append(Marker(int(marker_id), quad, h, float(side_px / side)))
    return markers, [q.reshape(4, 2) for q in rejected]


def marker_mask(image_shape, markers, margin=0.02):
    """uint8 mask (1 inside) of the marker quads, grown by `margin` of their side."""
    mask = np.zeros(image_shape, np.uint8)
    for m in markers:
        c = m.corners.mean(axis=0)
        quad = c + (m.corners - c) * (1.0 + 2 * margin)
        cv2.fillConvexPoly(mask, np.round(quad).astype(np.int32), 1)
    return mask


def assign_discs(markers, disc_uv, disc_diameter_px, gate_local=1.0):
    """For each marker the index of its disc, or a rejection reason.

    A disc belongs to a marker when it maps to within `gate_local` (units of d) of the local
    origin and its size there is about d. Returns (index per marker or -1, reason per marker).
    """
    n = len(markers)
    pick = np.full(n, -1)
    reasons = [""] * n
    disc_uv = np.asarray(disc_uv, float).reshape(-1, 2)
    for k, m in enumerate(markers):
        if not len(disc_uv):
            reasons[k] = "marker without a disc"
            continue
        local = m.to_local(disc_uv)
        dist = np.hypot(local[:, 0], local[:, 1])
        size = np.asarray(disc_diameter_px) / m.px_per_d
        ok = (dist < gate_local) & (size > 0.5) & (size < 2.0)
        if not ok.any():
            reasons[k] = "marker without a disc"
            continue
        pick[k] = int(np.flatnonzero(ok)[np.argmin(dist[ok])])
    for k in range(n):
        if pick[k] >= 0 and np.count_nonzero(pick == pick[k]) > 1:
            reasons[k] = "disc claimed by two markers"
    for k in range(n):
        if reasons[k]:
            pick[k] = -1
    return pick, reasons
