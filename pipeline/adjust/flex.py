"""Board flex in the bundle: a paraboloid bend of a board out of its plane (adjustment.board_flex).

A printed or glued board is not flat. With flex, a board's targets sit at

    z' = z + k1 (1 - u^2) + k2 (1 - v^2),   u = (x - x_mid) / x_half,  v = (y - y_mid) / y_half

in the board's own frame (x, y, z of its layout, metres), x_mid, x_half the centre and half
the extent of the board's layout in x (all its ids in the table, observed or not), likewise
y: u, v run over [-1, 1] across the board. k1, k2 (metres) are the sag at the board's centre
of a bend along x and along y; the edges u = +-1 (v = +-1) stay in the layout's plane. This is
mrcal's calobject_warp. The two unknowns of every flexed board are appended to the shared
"camera" columns of the reduced system after the board poses (pipeline/adjust/rigid.py), so
the Schur complement, the covariance and data snooping treat them like a common camera
parameter, and their std comes with the others. A flexed board is a rigid board (pose and
flex) or the datum board, whose pose stays fixed (the frame) while its flex is estimated: a
single board (a ChArUco board) is the datum and can still flex.

API (used by pipeline.adjust.engine.adjust(..., flex=table)):

    attach(layout, state, table) -> (layout, state): table (ids, board, xyz_m), e.g. a
        pipeline.boards.table.BoardLayout, of the boards to flex; every board of it with 3
        targets in the adjustment, none of them a point unknown, gets k1, k2 (start 0). The
        state's points of such a board must be its layout placed rigidly.
    point_derivative(layout, state) -> (P, 3, 2) dX/d(k1, k2) of every point
    jacobian(layout, d_flex, d_point, obs) -> (n, 2, 2 n_flex) d(observation)/d(k1, k2) of
        the observations `obs` (a slice) from d_flex = point_derivative(...)
    moved(layout, points, flex, step_reduced) -> (points, flex) after a step
    point_std(layout, state, cov, std) -> (P, 3) std with those of flexed points from their
        board's pose and flex covariance
    estimates(layout, state, cov) -> {board: {"k1": {"value", "std"}, "k2": ...}} metres

The current k sit in State.flex (n_flex, 2). A step moves a board's targets by dk along the
board's normal, which is the third axis of the rotation fitting the flexed layout to the
current points (Kabsch: exact, since the points are always the flexed layout placed rigidly).
"""

from dataclasses import dataclass, replace

import numpy as np

from pipeline.adjust.pairs import build_plan
from pipeline.adjust.rigid import append_shared
from pipeline.errors import InputError

TERMS = ("k1", "k2")


@dataclass(frozen=True)
class FlexLayout:
    """names: the flexed boards; per point of the adjustment: board (P,) index into names or
    -1, local_m (P, 3) its flat layout coordinates, basis (P, 2) 1 - u^2, 1 - v^2."""

    names: tuple
    board: np.ndarray
    local_m: np.ndarray
    basis: np.ndarray

    def subset(self, points):
        return replace(self, board=self.board[points], local_m=self.local_m[points],
                       basis=self.basis[points])


def bend_basis(xy, lo, hi):
    """(..., 2) 1 - u^2, 1 - v^2 of board-frame xy (..., 2) m on a board whose layout spans
    lo..hi (2,) in x and y: z' = z + bend_basis(...) @ (k1, k2) (module docstring)."""
    half = (np.asarray(hi, float) - lo) / 2
    return 1.0 - ((np.asarray(xy, float) - (np.asarray(lo, float) + half)) / half) ** 2


def _basis(table):
    """{id: (1 - u^2, 1 - v^2)} of every id of the table, normalised per board."""
    ids, board = tuple(table.ids), np.asarray(table.board, dtype=object)
    xy = np.asarray(table.xyz_m, float)[:, :2]
    out = np.zeros((len(ids), 2))
    for name in dict.fromkeys(board):
        rows = board == name
        lo, hi = xy[rows].min(0), xy[rows].max(0)
        half = (hi - lo) / 2
        if (half <= 0).any():
            raise InputError(f"board {name!r}: its layout has no extent in x or y; the flex "
                             "paraboloid needs the board's plane to be its x-y plane "
                             "(adjustment.board_flex: off)")
        out[rows] = bend_basis(xy[rows], lo, hi)
    return dict(zip(ids, out)), dict(zip(ids, np.asarray(table.xyz_m, float)))


def extend_unknowns(cam_index, labels, names):
    """cam_index and labels with k1, k2 of every flexed board appended as shared columns."""
    return append_shared(cam_index, labels, [f"board {b} flex {t}" for b in names for t in TERMS])


def flex_columns(layout):
    """(n_flex, 2) reduced-system column of each board's k1, k2 (the last shared columns)."""
    nf = len(layout.flex.names)
    if not nf or not layout.n_images:
        return np.zeros((0, 2), int)
    return (6 * layout.n_images + layout.cam_index[0, layout.cam_index.shape[1] - 2 * nf:]
            ).reshape(nf, 2)


def attach(layout, state, table):
    """(layout, state) with k1, k2 unknowns for every board of `table` whose targets in the
    adjustment are at least 3 and none a point unknown (rigid boards and the datum board)."""
    basis_of, local_of = _basis(table)
    board_of = dict(zip(map(str, table.ids), map(str, table.board)))
    named = np.array([board_of.get(p, "") for p in layout.point_ids], dtype=object)
    names = []
    for name in dict.fromkeys(b for b in named if b):
        rows = named == name
        if rows.sum() >= 3 and not layout.point_free[rows].any():
            names.append(name)
    if not names:
        return layout, state
    code = {b: j for j, b in enumerate(names)}
    board = np.array([code.get(b, -1) for b in named], int)
    on = board >= 0
    local, basis = np.zeros((layout.n_points, 3)), np.zeros((layout.n_points, 2))
    local[on] = [local_of[layout.point_ids[p]] for p in np.flatnonzero(on)]
    basis[on] = [basis_of[layout.point_ids[p]] for p in np.flatnonzero(on)]
    cam_index, labels = extend_unknowns(layout.cam_index, layout.cam_labels, names)
    flex = FlexLayout(tuple(names), board, local, basis)
    layout = replace(layout, flex=flex, cam_index=cam_index, cam_labels=labels,
                     plan=build_plan(layout.obs_image, layout.obs_point, layout.point_free,
                                     layout.n_images))
    return layout, replace(state, flex=np.zeros((len(names), 2)))


def normals(flex, points, values):
    """(n_flex, 3) each flexed board's normal (its frame's z axis) in the object frame: the
    rotation of the Kabsch fit of its flexed layout to its current points."""
    on = flex.board >= 0
    b = flex.board[on]
    nf = len(flex.names)
    local = flex.local_m[on].copy()
    local[:, 2] += (flex.basis[on] * values[b]).sum(1)
    counts = np.bincount(b, minlength=nf)[:, None]
    mean_l = np.stack([np.bincount(b, local[:, i], nf) for i in range(3)], 1) / counts
    mean_x = np.stack([np.bincount(b, points[on][:, i], nf) for i in range(3)], 1) / counts
    h = np.zeros((nf, 3, 3))
    np.add.at(h, b, (local - mean_l[b])[:, :, None] * (points[on] - mean_x[b])[:, None, :])
    u, _, vt = np.linalg.svd(h)
    det = np.sign(np.linalg.det(np.swapaxes(vt, 1, 2) @ np.swapaxes(u, 1, 2)))
    d = np.ones((nf, 3))
    d[:, 2] = det
    rotation = np.swapaxes(vt, 1, 2) @ (d[:, :, None] * np.swapaxes(u, 1, 2))  # x = R l + t
    return rotation[:, :, 2]


def point_derivative(layout, state):
    """(P, 3, 2) dX/d(k1, k2) of every point (0 off flexed boards)."""
    flex = layout.flex
    out = np.zeros((layout.n_points, 3, 2))
    on = flex.board >= 0
    n = normals(flex, state.points, state.flex)
    out[on] = n[flex.board[on]][:, :, None] * flex.basis[on][:, None, :]
    return out


def jacobian(layout, d_flex, d_point, obs=slice(None)):
    """(n, 2, 2 n_flex): d_point (n, 2, 3) of the observations `obs` times dX/dk = n (1 - u^2,
    1 - v^2) (d_flex, from point_derivative) for the observations of flexed points, else 0."""
    obs_point = layout.obs_point[obs]
    n_obs, nf = len(obs_point), len(layout.flex.names)
    out = np.zeros((n_obs, 2, nf, 2))
    board = layout.flex.board[obs_point]
    rows = np.flatnonzero(board >= 0)
    if len(rows):
        out[rows, :, board[rows]] = d_point[rows] @ d_flex[obs_point[rows]]
    return out.reshape(n_obs, 2, 2 * nf)


def moved(layout, points, values, step_reduced):
    """(points, flex values) after a step: `points` already moved by their board's pose step,
    each flexed point then by dk along its board's (moved) normal."""
    flex = layout.flex
    step = step_reduced[flex_columns(layout)]  # (nf, 2)
    on = flex.board >= 0
    n = normals(flex, points, values)
    b = flex.board[on]
    out = points.copy()
    out[on] += n[b] * (flex.basis[on] * step[b]).sum(1)[:, None]
    return out, values + step


def point_std(layout, state, cov, std):
    """(P, 3) `std` with the std of flexed points from the covariance of their board's pose
    (rigid boards) and flex: dX = [I, -[X - c]x] d(pose) + n (1 - u^2, 1 - v^2) dk."""
    from pipeline.adjust import rigid
    from pipeline.orient.geometry import skew

    flex = layout.flex
    rows = np.flatnonzero(flex.board >= 0)
    d_k = point_derivative(layout, state)[rows]  # (M, 3, 2)
    cols = flex_columns(layout)[flex.board[rows]]  # (M, 2)
    out = std.copy()
    board = layout.point_board[rows] if layout.point_board is not None else -np.ones(len(rows), int)
    rigid_rows = board >= 0
    jac, all_cols = d_k, cols
    if rigid_rows.any():  # pose columns too (zero derivative for the datum board's points)
        pose = rigid.pose_columns(layout)
        rel = state.points[rows] - rigid.centroids(layout, state.points)[np.maximum(board, 0)]
        d_pose = np.concatenate([np.broadcast_to(np.eye(3), rel.shape + (3,)), -skew(rel)], 2)
        d_pose = np.where(rigid_rows[:, None, None], d_pose, 0.0)
        pose_cols = np.where(rigid_rows[:, None], pose[np.maximum(board, 0)], cols[:, :1])
        jac = np.concatenate([d_pose, d_k], axis=2)
        all_cols = np.concatenate([pose_cols, cols], axis=1)
    m = cov.m[all_cols[:, :, None], all_cols[:, None, :]]
    var = np.einsum("nij,njk,nik->ni", jac, m, jac)
    out[rows] = cov.s0 * np.sqrt(np.clip(var, 0.0, None))
    return out


def estimates(layout, state, cov):
    """{board: {"k1": {"value", "std"}, "k2": ...}} in metres of every flexed board."""
    if layout.flex is None:
        return {}
    cols = flex_columns(layout)
    std = cov.s0 * np.sqrt(np.clip(np.diag(cov.m)[cols], 0.0, None))
    return {name: {t: {"value": float(state.flex[j, i]), "std": float(std[j, i])}
                   for i, t in enumerate(TERMS)}
            for j, name in enumerate(layout.flex.names)}
