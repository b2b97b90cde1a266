"""A run with targets.charuco (docs/charuco.md): corners as observations, the board as the
object frame, and re-finding through the calibrated camera.

- Detection (`measure_corners`, per image in measure.py's workers): cv2.aruco's corners, then
  with `refind` the model-guided re-finding through the nominal camera; rows in the
  observations form with kind `charuco` (cv2.aruco) or `charuco_model` (re-found).
- Without input.reference the board layout is the reference: every corner a fixed control
  point and datum control, so the board frame is the object frame and its printed size the
  block's scale (`board_setup`). Eccentricity is off: corners are points, not discs.
- After the first adjustment every image is measured again through the calibrated camera
  (`remeasure`), and the block adjusted once more.
"""

import dataclasses
import logging

import numpy as np

from pipeline import io
from pipeline.detect.charuco import Corners, detect_corners
from pipeline.detect.charuco_board import Board, corner_id
from pipeline.detect.charuco_refind import refind
from pipeline.detect.imageio import read_green

log = logging.getLogger(__name__)
KINDS = {"aruco": "charuco", "model": "charuco_model"}


def corner_rows(name, corners):
    """observations.csv rows (image, id, u, v, su, sv, kind) of a Corners."""
    return [[name, corner_id(n), *uv, *std, KINDS[src]]
            for n, uv, std, src in zip(corners.number, corners.uv_px, corners.std_px,
                                       corners.source)]


def measure_corners(name, green, cfg, camera):
    """(rows, summary, Corners) of one image: cv2.aruco corners, re-found through `camera`."""
    board = Board(cfg.targets.charuco)
    corners = detect_corners(green, board, cfg.targets.min_marker_px)
    n_aruco = len(corners)
    if cfg.targets.charuco.refind:
        corners, _ = refind(green, board, camera, corners)
    ok = len(corners) >= 4
    summary = {"status": "ok" if ok else "not identified", "found": len(corners),
               "coded": n_aruco, "uncoded": len(corners) - sum(s == "aruco"
                                                               for s in corners.source),
               "unmatched": 0, "rejected": 0, "markers_rejected": 0,
               "message": "" if ok else f"{len(corners)} ChArUco corners, fewer than 4"}
    return corner_rows(name, corners), summary, corners


def board_setup(cfg, reference):
    """(cfg, reference) of a ChArUco run: without a reference, the board layout with datum
    control; eccentricity off either way."""
    targets = dataclasses.replace(cfg.targets, eccentricity="off")
    adjustment = cfg.adjustment
    if reference is None:
        reference = Board(cfg.targets.charuco).reference()
        adjustment = dataclasses.replace(adjustment, datum="control")
        log.info("targets.charuco without input.reference: the board (%d corners) is the "
                 "object frame, datum control", len(reference.ids))
    return dataclasses.replace(cfg, targets=targets, adjustment=adjustment), reference


def remeasure(cfg, image_paths, observations, results):
    """Observations of every image measured again: the corners found so far (outliers
    included; the adjustment judges them again) re-found through the calibrated camera."""
    board = Board(cfg.targets.charuco)
    rows = []
    for path in image_paths:
        name = path.stem
        pick = np.flatnonzero(np.array(observations.images) == name)
        if not len(pick) or name not in results.images:
            continue
        numbers = np.array([int(observations.ids[i][1:]) for i in pick])
        start = Corners(numbers, observations.uv_px[pick], observations.sigma_px[pick],
                        tuple("aruco" if observations.extra["kind"][i] == "charuco" else "model"
                              for i in pick))
        corners, _ = refind(read_green(path), board, results.camera_model(name), start)
        rows += corner_rows(name, corners)
    uv_std = np.array([r[2:6] for r in rows], float).reshape(-1, 4)
    return io.Observations(tuple(r[0] for r in rows), tuple(r[1] for r in rows),
                           uv_std[:, :2].copy(), uv_std[:, 2:].copy(),
                           {"kind": [r[6] for r in rows]})
