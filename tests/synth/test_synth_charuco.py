"""`fisheye synth` with `charuco:` (pipeline.synth.charuco): poses, truth and images agree."""

import numpy as np

from pipeline import config, io
from pipeline.camera import gon_to_rad, object_to_camera
from pipeline.detect.charuco_board import Board
from pipeline.synth.charuco import board_poses, exterior_in_board
from pipeline.synth.config import synth_config
from tests.charuco_block import small_block, truth_camera


def test_truth_corners_are_the_projections_of_the_board_from_the_written_poses():
    folder, cfg = small_block()
    board, camera = Board(cfg.charuco.board), truth_camera(folder)
    poses = io.read_json(folder / "truth" / "camera.json")["images"]
    truth = io.read_observations(folder / "truth" / "observations.csv")
    index = board.reference().index()
    for name, pose in poses.items():
        exterior = np.r_[[pose[k] for k in ("X0", "Y0", "Z0")],
                         gon_to_rad([pose[k] for k in ("omega", "phi", "kappa")])]
        pick = np.flatnonzero(np.array(truth.images) == name)
        points = board.corners_m[[index[truth.ids[i]] for i in pick]]
        uv, ok = camera.project_px(object_to_camera(points, exterior))
        assert ok.all() and np.abs(uv - truth.uv_px[pick]).max() < 1e-6
        # the camera sees the printed face (board z < 0) and is in front of the board
        assert exterior[2] < 0


def test_poses_are_rigid_and_spread_over_the_field():
    cfg = synth_config({"charuco": {"views": 20}})
    board = Board(cfg.charuco.board)
    axes, origins = board_poses(cfg, board)
    assert np.allclose(axes @ np.swapaxes(axes, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(axes), 1.0)
    centres = origins + axes[:, :, :2] @ (np.array([12, 9]) * 0.06 / 2)
    incidence = np.degrees(np.arctan2(np.hypot(*centres[:, :2].T), -centres[:, 2]))
    assert incidence.max() > 55 and incidence.min() < 15
    centre, angles = exterior_in_board(axes[0], origins[0])
    assert np.allclose(object_to_camera(board.corners_m, np.r_[centre, angles]),
                       origins[0] + board.corners_m @ axes[0].T)


def test_block_has_images_and_a_run_config_with_the_board():
    folder, cfg = small_block()
    assert len(list((folder / "images").glob("*.png"))) == cfg.charuco.views
    run = config.load(folder / "config.yaml")
    assert run.targets.charuco == cfg.charuco.board and not run.input.reference
