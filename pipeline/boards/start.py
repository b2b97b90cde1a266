"""Start values of a block of boards: image poses on each board, boards chained into one frame.

1. Every image is resected on every board it sees with at least MIN_POINTS of its targets, with
   the board's layout as a local reference (P3P on unit rays + RANSAC,
   pipeline/orient/resection.py: valid past 90 degrees).
   The nominal camera (camera.c_mm, no distortion) is used: a board's resection tolerates c
   20 % off (the gate is 5 % of the diagonal), and the bundle's first stage (c, x0, y0 only)
   corrects it; a scan of c as in the coded bootstrap did not give better start values (a
   flat board seen square-on cannot tell c from its distance).
2. The datum board is the board seen in the most images (first in the layout on a tie): its
   frame is the block's. Every other board is placed through the image that sees it and an
   already placed board with the most points on both: X_b2 = R_b1 R_a1 R_a2^T x + ..., the
   strongest link first, until every board is placed.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import Camera, parameter_vector
from pipeline.errors import InputError
from pipeline.io import Reference
from pipeline.orient.resection import robust_resection

MIN_POINTS = 4          # targets of a board an image needs for a resection on it (P3P + 1)
GATE = 0.05             # RANSAC gate of the board resections, of the sensor diagonal


@dataclass(frozen=True)
class BoardStart:
    """reference: every board target in the datum board's frame (datum board: role control,
    its layout; others role tie, start values); rigid {id: board} of the boards whose pose is
    an unknown; poses {board: (R (3, 3), t (3,))} with X = R x + t; datum the datum board;
    c_mm the principal distance used; images {board: images that resected on it};
    left_out boards no image saw."""

    reference: Reference
    rigid: dict
    poses: dict
    datum: str
    c_mm: float
    images: dict
    left_out: tuple


def _camera(cfg, c_mm):
    return Camera(cfg.model, cfg.width_px, cfg.height_px, cfg.pixel_size_mm,
                  parameter_vector(c=c_mm))


def _groups(observations, layout):
    """{(image, board): (observation rows, layout rows)} with at least MIN_POINTS targets."""
    index, code = layout.index(), layout.board_code()
    rows = [(i, index[p]) for i, p in enumerate(observations.ids) if p in index]
    groups = {}
    for i, k in rows:
        groups.setdefault((observations.images[i], layout.names[code[k]]), []).append((i, k))
    return {key: (np.array([i for i, _ in v]), np.array([k for _, k in v]))
            for key, v in groups.items() if len(v) >= MIN_POINTS}


def _resections(observations, layout, groups, camera, rng):
    """{(image, board): (R_ab, C_ab, inliers)}: the camera's pose in the board's frame."""
    gate = GATE * np.hypot(camera.width_px, camera.height_px)
    out = {}
    for key, (obs_rows, lay_rows) in groups.items():
        est = robust_resection(observations.uv_px[obs_rows], layout.xyz_m[lay_rows], camera,
                               rng=rng, threshold_px=gate)
        if est.ok and est.inliers.sum() >= MIN_POINTS:
            out[key] = (est.rotation, est.exterior[:3], int(est.inliers.sum()))
    return out


def _check_seen(layout, seen):
    left_out = tuple(b for b in layout.names if not seen.get(b))
    once = [b for b in layout.names if len(seen.get(b, ())) == 1]
    if once:
        b = once[0]
        raise InputError(f"{layout.source}: fewer than two images of board {b!r} (only "
                         f"{seen[b][0]} sees {MIN_POINTS} of its targets); take more images "
                         "of it or remove it from the boards")
    if len(left_out) == len(layout.names):
        raise InputError(f"{layout.source}: no image sees {MIN_POINTS} targets of any board; "
                         "check the board ids against the detected target ids")
    return left_out


def _chain(poses_in_board, boards, datum):
    """{board: (R, t)} placed from the datum board along the strongest image links."""
    placed = {datum: (np.eye(3), np.zeros(3))}
    by_image = {}
    for (image, board), pose in poses_in_board.items():
        by_image.setdefault(image, {})[board] = pose
    while len(placed) < len(boards):
        best = None
        for seen in by_image.values():
            for b2, (r2, c2, n2) in seen.items():
                if b2 in placed:
                    continue
                for b1, (r1, c1, n1) in seen.items():
                    if b1 in placed and (best is None or min(n1, n2) > best[0]):
                        best = (min(n1, n2), b1, r1, c1, b2, r2, c2)
        if best is None:
            missing = [b for b in boards if b not in placed]
            raise InputError(f"no image links board {missing[0]!r} to the others "
                             f"({', '.join(sorted(placed))}); take an image that sees "
                             f"{MIN_POINTS} targets of it and of another board")
        _, b1, r1, c1, b2, r2, c2 = best
        rb1, tb1 = placed[b1]
        rotation = rb1 @ r1 @ r2.T               # R_b1 R_a1 = R_b2 R_a2
        placed[b2] = (rotation, rb1 @ c1 + tb1 - rotation @ c2)
    return placed


def board_start(observations, layout, camera_cfg, rng=None):
    """BoardStart of io.Observations on a boards.table.BoardLayout with the nominal
    config.CameraConfig; InputErrors for a board seen once or not linked to the others."""
    rng = np.random.default_rng(0) if rng is None else rng
    groups = _groups(observations, layout)
    if not groups:
        raise InputError(f"{layout.source}: no image sees {MIN_POINTS} targets of any board; "
                         "check the board ids against the detected target ids")
    c_mm = camera_cfg.c_mm
    poses_in_board = _resections(observations, layout, groups, _camera(camera_cfg, c_mm), rng)
    seen = {}
    for image, board in poses_in_board:
        seen.setdefault(board, []).append(image)
    left_out = _check_seen(layout, seen)
    boards = [b for b in layout.names if b not in left_out]
    datum = max(boards, key=lambda b: (len(seen[b]), -boards.index(b)))
    poses = _chain(poses_in_board, boards, datum)
    code = layout.board_code()
    pick = np.array([layout.names[c] in poses for c in code], bool)
    xyz = np.array([poses[layout.names[c]][0] @ x + poses[layout.names[c]][1]
                    for c, x in zip(code[pick], layout.xyz_m[pick])]).reshape(-1, 3)
    ids = tuple(np.array(layout.ids, dtype=object)[pick])
    roles = tuple("control" if b == datum else "tie"
                  for b in np.array(layout.board, dtype=object)[pick])
    reference = Reference(ids, xyz, np.full((len(ids), 3), np.nan), roles)
    rigid = {p: b for p, b in zip(layout.ids, layout.board) if b in poses and b != datum}
    return BoardStart(reference, rigid, poses, datum, c_mm,
                      {b: tuple(seen[b]) for b in boards}, left_out)
