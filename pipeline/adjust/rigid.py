"""Rigid boards in the bundle: a board's layout is known geometry, its pose the unknown.

API (used by pipeline.adjust.engine.adjust(..., boards=...)):

    attach(layout, state, boards) -> (layout, state)
        boards: {target id: board name} of the boards whose pose is unknown. Every point of
        the layout on such a board stops being a point unknown (point_free False) and moves
        with its board: 6 pose unknowns per board (a translation and a small rotation about
        the centroid of its observed points) are appended to the shared "camera" columns of
        the reduced system, so the Schur complement, the covariance and data snooping treat
        them like a common camera parameter. The state's points of a board must already be
        one rigid transform of the board's layout (start values from pipeline.boards.start).
    jacobian(layout, state, d_point, obs) -> (M, 2, 6 n_boards) d(observation)/d(board poses)
        of the observations `obs` (a slice)
    moved(layout, old_points, new_points, step_reduced) -> points after a step
    point_std(layout, state, cov) -> (P, 3) a posteriori std of the board points (from the
        pose covariance; other points are left 0)
    pose_columns(layout) -> (n_boards, 6) reduced-system column of each pose unknown

The datum board (the first one, docs/unsurveyed.md) is not attached: its points are control
points with its layout as fixed coordinates, so the frame is that board's and the scale the
layout's. The points of a rigid board keep their exact layout: the pose update
X <- c + dt + exp([dw]x) (X - c) is a rigid motion.
"""

import numpy as np

from pipeline.adjust.pairs import build_plan
from pipeline.orient.geometry import rotation_from_vector, skew

POSE = ("tX", "tY", "tZ", "rX", "rY", "rZ")


def append_shared(cam_index, labels, names):
    """cam_index (n_images, k + len(names)) and labels with unknowns of these names appended
    as columns shared by every image (label image None): board poses, board flex."""
    extra = len(labels) + np.arange(len(names))
    labels = tuple(labels) + tuple((name, None) for name in names)
    extra = np.broadcast_to(extra, (cam_index.shape[0], len(extra)))
    return np.concatenate([cam_index, extra], axis=1).astype(int), labels


def extend_unknowns(cam_index, labels, board_names):
    """cam_index (n_images, k + 6 nb) and labels with the board pose unknowns appended."""
    return append_shared(cam_index, labels,
                         [f"board {b} {p}" for b in board_names for p in POSE])


def pose_columns(layout):
    k, nb = len(layout.estimated), len(layout.board_names)
    cols = 6 * layout.n_images + layout.cam_index[0, k:k + 6 * nb] if layout.n_images \
        else np.zeros(0, int)
    return cols.reshape(-1, 6)


def centroids(layout, points):
    """(n_boards, 3) centroid of each board's points in the layout."""
    board = layout.point_board
    on = board >= 0
    n = len(layout.board_names)
    counts = np.maximum(np.bincount(board[on], minlength=n), 1)
    return np.stack([np.bincount(board[on], points[on, i], minlength=n) for i in range(3)],
                    1) / counts[:, None]


def attach(layout, state, boards):
    """(layout, state) with the points of `boards` ({id: board name}) as rigid bodies; boards
    with fewer than 3 points in the layout stay free points (a pose needs three)."""
    from dataclasses import replace

    from pipeline.adjust.problem import camera_unknowns

    named = np.array([boards.get(pid, "") for pid in layout.point_ids], dtype=object)
    names, counts = np.unique(named[named != ""], return_counts=True)
    names = tuple(str(n) for n, c in zip(names, counts) if c >= 3)
    order = tuple(b for b in dict.fromkeys(boards.values()) if b in names)
    code = {b: j for j, b in enumerate(order)}
    point_board = np.array([code.get(b, -1) for b in named], int)
    if not order:
        return layout, state
    point_free = layout.point_free & (point_board < 0)
    cam_index, labels = camera_unknowns(layout.interior, layout.estimated, layout.images)
    cam_index, labels = extend_unknowns(cam_index, labels, order)
    layout = replace(layout, point_free=point_free, point_board=point_board, board_names=order,
                     cam_index=cam_index, cam_labels=labels,
                     plan=build_plan(layout.obs_image, layout.obs_point, point_free,
                                     layout.n_images))
    return layout, state


def jacobian(layout, state, d_point, obs=slice(None)):
    """(M, 2, 6 n_boards): d_point (M, 2, 3) of the observations `obs` (a slice of the
    layout's) times dX/d(pose) = [I, -[X - c]x] for observations of board points, else 0."""
    obs_point = layout.obs_point[obs]
    n_obs, nb = len(obs_point), len(layout.board_names)
    out = np.zeros((n_obs, 2, nb, 6))
    board = layout.point_board[obs_point]
    rows = np.flatnonzero(board >= 0)
    if len(rows):
        rel = state.points[obs_point[rows]] - centroids(layout, state.points)[board[rows]]
        d_x = np.concatenate([np.broadcast_to(np.eye(3), rel.shape + (3,)), -skew(rel)], axis=2)
        out[rows, :, board[rows]] = d_point[rows] @ d_x
    return out.reshape(n_obs, 2, 6 * nb)


def moved(layout, old_points, new_points, step_reduced):
    """new_points with every board point moved rigidly by its board's step."""
    steps = step_reduced[pose_columns(layout)]  # (nb, 6)
    board = layout.point_board
    rows = np.flatnonzero(board >= 0)
    c = centroids(layout, old_points)
    rot = rotation_from_vector(steps[:, 3:])
    rel = old_points[rows] - c[board[rows]]
    out = new_points.copy()
    b = board[rows]
    out[rows] = c[b] + steps[b, :3] + (rot[b] @ rel[..., None])[..., 0]
    return out


def point_std(layout, state, cov):
    """(P, 3) a posteriori std of the points of rigid boards from their pose covariance."""
    std = np.zeros((layout.n_points, 3))
    board = layout.point_board
    if board is None:
        return std
    cols = pose_columns(layout)
    rows = np.flatnonzero(board >= 0)
    rel = state.points[rows] - centroids(layout, state.points)[board[rows]]
    d_x = np.concatenate([np.broadcast_to(np.eye(3), rel.shape + (3,)), -skew(rel)], axis=2)
    m = cov.m[cols[:, :, None], cols[:, None, :]]  # (nb, 6, 6)
    var = np.einsum("nij,njk,nik->ni", d_x, m[board[rows]], d_x)
    std[rows] = cov.s0 * np.sqrt(np.clip(var, 0.0, None))
    return std
