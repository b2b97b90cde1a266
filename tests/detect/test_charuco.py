"""ChArUco corners (pipeline.detect.charuco*) against rendered truth and OpenCV's layout."""

import numpy as np
import pytest
from scipy.special import erf

from pipeline.camera import nominal_camera
from pipeline.config import CameraConfig, CharucoConfig
from pipeline.detect import charuco
from pipeline.detect.charuco import aruco_corners, corner_std, detect_corners, subpix
from pipeline.detect.charuco_board import Board
from pipeline.detect.charuco_noise import noise_model
from pipeline.detect.charuco_refind import refind
from pipeline.detect.imageio import read_green
from tests.charuco_block import small_block, truth_camera, truth_table

BOARD = Board(CharucoConfig())


@pytest.mark.parametrize("legacy", [False, True])
@pytest.mark.parametrize("squares_y", [5, 6])
def test_board_texture_is_opencvs_board_image(legacy, squares_y):
    board = Board(CharucoConfig(squares_x=7, squares_y=squares_y, square_m=0.06,
                                marker_m=0.045, legacy_pattern=legacy))
    image = board.cv_board.generateImage((7 * 120, squares_y * 120), marginSize=0, borderBits=1)
    v, u = np.mgrid[:image.shape[0], :image.shape[1]]
    xy = np.stack([(u + 0.5) / 2000.0, (v + 0.5) / 2000.0], -1)  # 120 px per 0.06 m
    assert np.array_equal(board.reflectance(xy) > 0.5, image > 127)


def test_corner_numbering_is_opencvs():
    corners = np.asarray(BOARD.cv_board.getChessboardCorners(), float)
    assert np.allclose(BOARD.corners_m, corners)
    assert BOARD.ids[0] == "c0" and np.allclose(BOARD.corners_m[0], [0.06, 0.06, 0])
    assert np.allclose(BOARD.corners_m[11], [0.06, 0.12, 0])  # row by row, 11 per row
    assert BOARD.reference().roles == ("control",) * 88


def _images():
    folder, _ = small_block()
    return folder, sorted((folder / "images").glob("*.png"))


def _errors(corners, name, table):
    """Distances to the truth (K,) and incidences (K,); KeyError for a corner not in truth."""
    uv = np.array([table[(name, f"c{n}")][0] for n in corners.number]).reshape(-1, 2)
    inc = np.array([table[(name, f"c{n}")][1] for n in corners.number])
    return corners.uv_px - uv, inc


def test_aruco_corners_are_measured_against_truth_with_an_honest_std():
    folder, images = _images()
    table = truth_table(folder)
    err, ratio = [], []
    for path in images:
        corners = detect_corners(read_green(path), BOARD, 8.0)
        assert len(corners) >= 20
        e, _ = _errors(corners, path.stem, table)
        err.append(e)
        ratio.append(e / corners.std_px)
    err, ratio = np.concatenate(err), np.concatenate(ratio)
    assert np.abs(err).max() < 1.0
    assert np.sqrt(np.mean(err**2)) < 0.1
    assert 0.5 < np.sqrt(np.mean(ratio**2)) < 2.0


@pytest.mark.parametrize("which", ["truth", "nominal"])
def test_refinding_measures_corners_towards_the_edge_that_cv2_aruco_misses(which):
    folder, images = _images()
    table = truth_table(folder)
    truth = truth_camera(folder)
    camera = truth if which == "truth" else nominal_camera(CameraConfig(
        width_px=truth.width_px, height_px=truth.height_px, pixel_size_mm=truth.pixel_size_mm,
        c_mm=8.0))
    plain_edge = ours_edge = plain_all = ours_all = 0
    err = []
    for path in images:
        green = read_green(path)
        number, _, _ = aruco_corners(green, BOARD, 8.0)
        found, pose = refind(green, BOARD, camera, detect_corners(green, BOARD, 8.0))
        assert pose is not None
        e, inc = _errors(found, path.stem, table)  # no corner outside the truth
        err.append(e)
        plain_inc = np.array([table[(path.stem, f"c{n}")][1] for n in number])
        plain_edge += int((plain_inc > 75).sum())
        ours_edge += int((inc > 75).sum())
        plain_all, ours_all = plain_all + len(number), ours_all + len(found)
    err = np.concatenate(err)
    assert np.abs(err).max() < 0.5
    assert np.sqrt(np.mean(err**2)) < 0.1
    assert ours_all >= 1.2 * plain_all
    assert ours_edge > plain_edge


def _corner_image(rng, a, b, centre, size=41, blur=0.8):
    """A blurred checker corner (black 0.05, white 0.9) at `centre` with noise a I + b."""
    v, u = np.mgrid[:size, :size].astype(float)
    s = np.sqrt(2) * blur
    image = 0.475 + 0.425 * erf((u - centre[0]) / s) * erf((v - centre[1]) / s)
    return (image + rng.standard_normal(image.shape) * np.sqrt(a * image + b)).astype(np.float32)


def test_noise_model_recovers_the_sensor_noise():
    rng = np.random.default_rng(1)
    a, b = 5e-5, 4e-6
    image = np.tile(_corner_image(rng, a, b, (20.3, 20.7), size=400, blur=0.8), (1, 1))
    est_a, est_b = noise_model(image, step=1)
    for level in (0.05, 0.9):
        assert np.sqrt(est_a * level + est_b) == pytest.approx(np.sqrt(a * level + b), rel=0.2)


def test_corner_std_noise_part_matches_monte_carlo(monkeypatch):
    monkeypatch.setattr(charuco, "MODEL_STD_PX_WINDOW", 0.0)
    rng = np.random.default_rng(2)
    a, b, centre, half = 2e-4, 1e-5, np.array([20.3, 20.6]), np.array([5])
    found, predicted = [], []
    for _ in range(300):
        image = _corner_image(rng, a, b, centre)
        q, moved = subpix(image, (centre + 0.4)[None], half)
        assert moved.all()
        found.append(q[0])
        predicted.append(corner_std(image, q, half, (a, b))[0])
    scatter = np.std(np.array(found), axis=0)
    assert np.abs(np.mean(found, axis=0) - centre).max() < 0.05  # cornerSubPix's own bias
    assert np.allclose(np.mean(predicted, axis=0), scatter, rtol=0.2)


def test_overlay_marks_each_corner_in_its_colour():
    from pipeline.detect.charuco_overlay import COLOURS, draw_corners

    _, images = _images()
    green = read_green(images[0])
    corners = detect_corners(green, BOARD, 8.0)
    img = draw_corners(green.data, corners)
    assert img.shape == green.shape + (3,)
    u, v = np.rint(corners.uv_px[0]).astype(int)
    assert tuple(img[v, u + 2]) == COLOURS["aruco"]  # on the arm of its cross


def test_refinding_measures_corners_past_90_degrees(tmp_path):
    from pipeline.synth.charuco import write_charuco_block
    from pipeline.synth.config import synth_config

    cfg = synth_config({"camera": {"width_px": 1125, "height_px": 750, "pixel_size_mm": 0.032,
                                   "model": "equidistant", "field_of_view_deg": 190.0},
                        "charuco": {"views": 6, "max_incidence_deg": 85.0, "distance_m": 0.45},
                        "render": {"supersample": 4}})
    write_charuco_block(cfg, tmp_path, views=())  # the truth first: which views reach past 90
    table = truth_table(tmp_path)
    wide = sorted({image for (image, _), (_, alpha) in table.items() if alpha > 90})[:2]
    write_charuco_block(cfg, tmp_path, views=[int(name.split("_")[1]) for name in wide])
    camera, beyond = truth_camera(tmp_path), []
    for name in wide:
        green = read_green(tmp_path / "images" / f"{name}.png")
        found, _ = refind(green, BOARD, camera, detect_corners(green, BOARD, 8.0))
        err, inc = _errors(found, name, table)
        assert np.abs(err).max() < 0.5
        beyond.append(np.linalg.norm(err[inc > 90], axis=1))
    beyond = np.concatenate(beyond)
    assert len(beyond) >= 5 and np.sqrt(np.mean(beyond**2)) < 0.15


def test_a_window_reaching_past_the_image_circle_is_refused():
    from pipeline.detect.charuco_refind import _unclipped

    rng = np.random.default_rng(3)
    image = _corner_image(rng, 5e-5, 1e-7, (20.0, 20.0))
    offsets = np.array([[[-3, -3], [3, -3], [-3, 3], [3, 3]]], float)
    black = np.array([[False, True, True, False]])  # (u - c) (v - c) > 0 is white here
    args = (np.array([[20.0, 20.0]]), np.array([5]), offsets, black, (5e-5, 1e-7))
    assert _unclipped(image, *args).all()
    clipped = image.copy()
    clipped[:, 24:] = 0.0  # the dark beyond the image circle, 4 px from the corner
    assert not _unclipped(clipped, *args).any()
