"""Calibration on boards: coded targets, uncoded dots named through the layouts, scale."""

import dataclasses

import numpy as np
import pytest

from pipeline.boards.block import adjust_on_boards
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block, split_coded


@pytest.fixture(scope="module")
def run():
    bb = board_block(np.random.default_rng(7), noise_px=0.1)
    coded, unidentified, truth_ids = split_coded(bb.block.observations)
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    out = adjust_on_boards(coded, bb.layout, camera, AdjustmentConfig(), unidentified)
    return bb, out, unidentified, truth_ids


def test_uncoded_dots_named_without_a_wrong_id(run):
    bb, out, unidentified, truth_ids = run
    truth = dict(zip(unidentified.ids, truth_ids))
    obs = out.observations
    # named rows are appended after the coded ones, in order of the discs they came from
    n_coded = len(obs) - out.results.survey["boards"]["dots_named"]["named"]
    named = list(zip(obs.images[n_coded:], obs.ids[n_coded:], map(tuple, obs.uv_px[n_coded:])))
    by_uv = {(img, tuple(uv)): p for img, p, uv in zip(unidentified.images, unidentified.ids,
                                                         map(tuple, unidentified.uv_px))}
    wrong = [p for img, p, uv in named if truth[by_uv[(img, uv)]] != p]
    assert not wrong
    assert len(named) >= 0.95 * len(unidentified)


def test_scale_and_camera_from_the_boards(run):
    bb, out, _, _ = run
    data = out.results.to_json()
    assert data["scale"] == "boards"
    for name, truth in zip(PARAM_NAMES, TRUTH_PARAMS):
        entry = data["interior"]["common"][name]
        assert abs(entry["value"] - truth) < 3.5 * entry["std"], name
    # Distances between points of different boards are the truth's (the layout's metre).
    truth = dict(zip(bb.block.reference.ids, bb.block.reference.xyz_m))
    ids = [p for p in data["points"] if p in truth]
    xyz = np.array([[data["points"][p][a]["value"] for a in "XYZ"] for p in ids])
    t = np.array([truth[p] for p in ids])
    i, j = np.triu_indices(len(ids), 1)
    far = np.linalg.norm(t[i] - t[j], axis=1) > 2.0
    ratio = np.linalg.norm(xyz[i] - xyz[j], axis=1)[far] / np.linalg.norm(t[i] - t[j], axis=1)[far]
    assert abs(np.median(ratio) - 1.0) < 1e-4
    assert set(data["boards"]["boards"]) == set(bb.layout.names)


def _write(tmp_path, bb, boards_text=None):
    from pipeline import io
    from pipeline.boards.table import write_boards

    io.write_observations(tmp_path / "observations.csv", bb.block.observations)
    if boards_text is None:
        write_boards(tmp_path / "boards.csv", bb.layout)
    else:
        (tmp_path / "boards.csv").write_text(boards_text)
    config = tmp_path / "config.yaml"
    config.write_text("camera: {model: equisolid, c_mm: 9.6}\n"
                      "input: {observations: observations.csv, boards: boards.csv}\n"
                      "output: {dir: out}\n", encoding="utf-8")
    return config


def test_fisheye_adjust_on_boards_writes_results_and_points(tmp_path, capsys):
    import json

    from pipeline.cli import main

    bb = board_block(np.random.default_rng(2), noise_px=0.1, n_boards=5)
    assert main(["adjust", str(_write(tmp_path, bb))]) == 0
    out = json.loads((tmp_path / "out" / "results.json").read_text())
    assert out["scale"] == "boards" and out["boards"]["datum"] in bb.layout.names
    assert 0.085 < out["sigma0_px"] < 0.115
    # targets.eccentricity auto: the disc centres corrected on the boards too (metres).
    assert out["eccentricity"]["n"] > 0.9 * out["n_image_points"]
    points = (tmp_path / "out" / "points.csv").read_text().splitlines()
    assert len(points) == 1 + len(out["points"])


def test_fisheye_adjust_bad_boards_exits_2(tmp_path, capsys):
    from pipeline.cli import main

    bb = board_block(np.random.default_rng(2), n_boards=2)
    text = "board,id,x,y\nA,S1.0,0,0\nA,S1.1,1,0\nB,S1.1,0,1\n"
    assert main(["adjust", str(_write(tmp_path, bb, text))]) == 2
    err = capsys.readouterr().err.strip()
    assert "boards.csv:4: id 'S1.1' is in boards 'A' and 'B'" in err and "\n" not in err


def test_fisheye_run_checks_boards_csv_before_detection(tmp_path, capsys):
    from pipeline.cli import main

    (tmp_path / "images").mkdir()
    (tmp_path / "boards.csv").write_text("board,id,x,y\nA,1,0,0\nA,2,1,0\n")
    config = tmp_path / "config.yaml"
    config.write_text("input: {images: images, boards: boards.csv}\noutput: {dir: out}\n")
    assert main(["run", str(config)]) == 2
    err = capsys.readouterr().err
    assert "board 'A' has 2 id(s); a board needs at least 3" in err


def test_a_board_no_image_resects_on_is_placed_by_its_intersected_coded_targets():
    bb = board_block(np.random.default_rng(7), noise_px=0.1)
    coded, unidentified, truth_ids = split_coded(bb.block.observations)
    # Board S3 keeps only 3 of its coded targets: no image can be resected on it.
    keep = np.array([not p.startswith("S3.") or p in ("S3.0", "S3.4", "S3.24")
                     for p in coded.ids])
    camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
    out = adjust_on_boards(coded.subset(keep), bb.layout, camera, AdjustmentConfig(),
                           unidentified)
    assert "S3" in out.start.left_out
    assert "S3" in out.result.layout.board_names  # a rigid body in the final bundle
    truth = {(i, tuple(uv)): p for i, uv, p in zip(unidentified.images,
                                                    map(tuple, unidentified.uv_px), truth_ids)}
    obs = out.observations
    named = [(truth[(i, tuple(uv))], p) for i, p, uv in zip(obs.images, obs.ids, obs.uv_px)
             if (i, tuple(uv)) in truth]
    assert all(t == p for t, p in named)
    assert sum(p.startswith("S3.") for _, p in named) > 100
