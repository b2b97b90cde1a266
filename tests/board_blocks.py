"""Observation-level blocks of rigid boards (printed sheets) in the paper's room, with truth."""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.boards.table import BoardLayout
from pipeline.config import CameraConfig
from tests.blocks import SENSOR, TRUTH_PARAMS, look_rotation, make_block, room_exteriors


@dataclass(frozen=True)
class BoardBlock:
    block: object          # tests.blocks.Block (reference: the truth in the room frame)
    layout: BoardLayout    # every board's ids and coordinates in its own frame
    poses: tuple           # (R (3, 3), t (3,)) per board: X_room = R x + t


def sheet_grid(nx=8, ny=6, pitch=0.035):
    gx, gy = np.meshgrid((np.arange(nx) - (nx - 1) / 2) * pitch,
                         (np.arange(ny) - (ny - 1) / 2) * pitch)
    return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1)


def sheet_poses(rng, n, size=(4.0, 5.0, 3.0)):
    """n random sheet poses on the walls and the floor of the room, facing into it."""
    poses = []
    faces = [((1, 0, 0), 0), ((-1, 0, 0), 0), ((0, 1, 0), 1), ((0, -1, 0), 1), ((0, 0, 1), 2)]
    for k in range(n):
        normal, axis = faces[k % len(faces)]
        normal = np.array(normal, float)
        point = rng.uniform(0.3, 0.7, 3) * np.array(size)
        point[axis] = 0.0 if normal[axis] > 0 else size[axis]
        rot = look_rotation(-normal, roll_rad=rng.uniform(-np.pi, np.pi))  # z = normal
        poses.append((rot, point))
    return tuple(poses)


def board_block(rng, n_boards=8, noise_px=0.0, grid=None, size=(4.0, 5.0, 3.0)):
    grid = sheet_grid() if grid is None else grid
    poses = sheet_poses(rng, n_boards, size)
    names = [f"S{k + 1}" for k in range(n_boards)]
    ids = [f"{b}.{i}" for b in names for i in range(len(grid))]
    points = np.vstack([grid @ r.T + t for r, t in poses])
    camera = CameraConfig(*SENSOR[:2], SENSOR[2], "equisolid", 8.0)
    block = make_block(rng, points, room_exteriors(size), TRUTH_PARAMS, camera, noise_px,
                       ids=ids)
    layout = BoardLayout.from_rows(np.repeat(names, len(grid)), ids,
                                   np.tile(grid, (n_boards, 1)))
    return BoardBlock(block, layout, poses)


def split_coded(observations, coded_every=4):
    """(coded observations, unidentified discs with provisional ids ?K, their true ids): every
    coded_every-th target of a board carries a marker, the rest are uncoded dots."""
    number = np.array([int(p.split(".")[1]) for p in observations.ids])
    coded = number % coded_every == 0
    disc = observations.subset(~coded)
    provisional = tuple(f"?{k}" for k in range(len(disc)))
    unidentified = dataclasses.replace(disc, ids=provisional)
    return observations.subset(coded), unidentified, disc.ids
