"""Diagnostic overlay of one image: accepted discs with ids, unmatched discs, rejected
candidates with their reasons, and the ArUco markers read."""

import cv2
import numpy as np

from pipeline.detect.imageio import linear_to_srgb8

GREEN, YELLOW, RED, BLUE, ORANGE = (60, 220, 60), (0, 230, 255), (40, 40, 255), (255, 160, 0), \
    (0, 140, 255)


def draw(linear, detections, ids, status, max_side=3000):
    """BGR uint8 overlay; `ids`/`status` per accepted detection (from identification)."""
    img = cv2.cvtColor(linear_to_srgb8(linear), cv2.COLOR_GRAY2BGR)
    s = min(1.0, max_side / max(img.shape[:2]))
    if s < 1.0:
        img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
    font = cv2.FONT_HERSHEY_SIMPLEX

    def pt(uv):
        return int(round(uv[0] * s)), int(round(uv[1] * s))

    for m in detections.markers:
        cv2.polylines(img, [np.round(m.corners * s).astype(np.int32)], True, BLUE, 1)
    for m, reason in detections.marker_rejections:
        cv2.polylines(img, [np.round(m.corners * s).astype(np.int32)], True, ORANGE, 1)
        cv2.putText(img, f"{m.marker_id}: {reason}", pt(m.corners[0]), font, 0.35, ORANGE, 1)
    for r in detections.rejected:
        u, v = pt(r.centre)
        cv2.drawMarker(img, (u, v), RED, cv2.MARKER_TILTED_CROSS, 6, 1)
        if r.reason != "inside an ArUco marker":  # the marker's outline says it already
            cv2.putText(img, r.reason[:28], (u + 4, v - 3), font, 0.3, RED, 1)
    for d, pid, st in zip(detections.accepted, ids, status):
        colour = GREEN if pid is not None else YELLOW
        radius = max(int(round(0.5 * d.diameter_px * s)) + 2, 3)
        cv2.circle(img, pt(d.uv_px), radius, colour, 1)
        label = str(pid) if pid is not None else st[:28]
        cv2.putText(img, label, (pt(d.uv_px)[0] + radius, pt(d.uv_px)[1]), font, 0.4, colour, 1)
    return img


def write(path, image_bgr):
    ok = cv2.imwrite(str(path), image_bgr, [cv2.IMWRITE_JPEG_QUALITY, 85])
    if not ok:
        raise OSError(f"cannot write overlay {path}")
