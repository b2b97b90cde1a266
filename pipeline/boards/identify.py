"""Uncoded dots of a board named through its coded targets and its layout.

Once the block of coded targets is adjusted, every board has a pose in the block's frame (its
layout fitted to its adjusted targets) and every oriented image its pose and camera. Each board
target not yet measured in an image is projected through the adjusted camera model (so the
prediction holds to the edge of a fisheye's image circle, where a homography of the board would
not), if the board faces the camera. The disc of that image's unidentified discs nearest the
prediction gets the target's id when it lies within the gate and nothing else could be meant:
no second disc within 2 x the gate of the prediction, and no second prediction within 2 x the
gate of the disc. An ambiguous dot stays unnamed rather than get a wrong id.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.camera import Camera
from pipeline.io import Observations
from pipeline.orient.geometry import camera_points, similarity_transform


@dataclass(frozen=True)
class Named:
    rows: np.ndarray    # (M,) rows of the unidentified discs that got an id
    ids: tuple          # (M,) their ids
    n_ambiguous: int    # predictions left unnamed because two candidates were too close


def board_poses(result, layout):
    """{board: (R, t)} X = R x + t of every board with 3 adjusted targets, from the adjusted
    points of an AdjustmentResult (rigid: the scale of the fit is not applied)."""
    index = {p: i for i, p in enumerate(result.point_ids)}
    poses = {}
    for name in layout.names:
        ids, xyz = layout.of(name)
        pick = [k for k, p in enumerate(ids) if p in index]
        if len(pick) < 3:
            continue
        fit = similarity_transform(xyz[pick], result.points_m[[index[ids[k]] for k in pick]])
        if fit is not None:  # t from the rotation alone: the centroids coincide
            src, dst = xyz[pick].mean(0), result.points_m[[index[ids[k]] for k in pick]].mean(0)
            poses[name] = (fit[1], dst - fit[1] @ src)
    return poses


def placed(layout, poses):
    """(ids, xyz (N, 3)) of every target of the boards in `poses`, in the block's frame."""
    code = layout.board_code()
    pick = np.flatnonzero([layout.names[c] in poses for c in code])
    xyz = np.array([poses[layout.names[code[i]]][0] @ layout.xyz_m[i]
                    + poses[layout.names[code[i]]][1] for i in pick]).reshape(-1, 3)
    return tuple(layout.ids[i] for i in pick), xyz


def _predicted(result, camera_cfg, image, ids, xyz, normals):
    """(uv (M, 2), keep (M,)) of board targets projected into an adjusted image."""
    a = result.images.index(image)
    state = result.state
    camera = Camera(camera_cfg.model, camera_cfg.width_px, camera_cfg.height_px,
                    camera_cfg.pixel_size_mm, state.params[a])
    uv, ok = camera.project_px(camera_points(xyz, state.rotation[a], state.centre[a]))
    facing = ((state.centre[a] - xyz) * normals).sum(1) > 0
    return uv, ok & facing


def name_dots(result, layout, poses, unidentified, known, camera_cfg, gate_px):
    """Named: ids for unidentified discs (io.Observations, provisional ids) of the images of
    an AdjustmentResult, from the board poses; `known` (image, id) pairs are not predicted."""
    ids, xyz = placed(layout, poses)
    board = np.array([layout.board[layout.index()[p]] for p in ids], dtype=object)
    normals = np.array([poses[b][0][:, 2] for b in board]).reshape(-1, 3)
    rows, names, ambiguous = [], [], 0
    images = np.array(unidentified.images, dtype=object)
    for image in result.images:
        discs = np.flatnonzero(images == image)
        if not len(discs):
            continue
        todo = np.array([(image, p) not in known for p in ids], bool)
        uv, keep = _predicted(result, camera_cfg, image, ids, xyz, normals)
        keep &= todo
        if not keep.any():
            continue
        pred = np.flatnonzero(keep)
        disc_uv = unidentified.uv_px[discs]
        dist, near = cKDTree(disc_uv).query(uv[pred], k=min(2, len(discs)))
        dist, near = dist.reshape(len(pred), -1), near.reshape(len(pred), -1)
        second = dist[:, 1] if dist.shape[1] > 1 else np.full(len(pred), np.inf)
        hit = dist[:, 0] <= gate_px
        clear = second > 2 * gate_px
        # The disc's side: another prediction (of any board target) near the same disc.
        crowd = cKDTree(uv[keep]).query(disc_uv[near[:, 0]], k=min(2, len(pred)))[0]
        crowd = crowd.reshape(len(pred), -1)
        alone = crowd[:, 1] > 2 * gate_px if crowd.shape[1] > 1 else np.ones(len(pred), bool)
        good = hit & clear & alone
        ambiguous += int((hit & ~good).sum())
        rows.extend(discs[near[good, 0]])
        names.extend(ids[i] for i in pred[good])
    return Named(np.array(rows, int), tuple(names), ambiguous)


def with_named(observations, unidentified, named):
    """The observations plus the named discs under their ids."""
    rows = named.rows
    keys = [k for k in observations.extra if k in unidentified.extra]
    extra = {k: list(observations.extra[k]) + [unidentified.extra[k][i] for i in rows]
             for k in keys}
    return Observations(observations.images + tuple(unidentified.images[i] for i in rows),
                        observations.ids + named.ids,
                        np.vstack([observations.uv_px, unidentified.uv_px[rows]]),
                        np.vstack([observations.sigma_px, unidentified.sigma_px[rows]]), extra)
