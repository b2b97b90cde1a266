"""`fisheye synth` with survey.sheets: board sheets at random poses on the walls and floor, their
boards.csv the truth up to each sheet's pose, a run config without reference; and the block
calibrates on its boards from the exact projections with noise."""

import dataclasses

import numpy as np
import pytest
import yaml

from pipeline import io
from pipeline.boards.block import adjust_on_boards
from pipeline.boards.table import read_boards
from pipeline.camera import PARAM_NAMES
from pipeline.config import load
from pipeline.orient.geometry import similarity_transform
from pipeline.synth import build_scene, synth_config
from pipeline.synth.block import write_truth


@pytest.fixture(scope="module")
def sheet_block(tmp_path_factory):
    out = tmp_path_factory.mktemp("sheets")
    scene = build_scene(synth_config({"survey": {"reference": False, "sheets": 8}}))
    write_truth(scene, out)
    return out, scene


def test_sheets_lie_flat_on_walls_and_floor_apart(sheet_block):
    out, scene = sheet_block
    t, room = scene.targets, scene.room
    assert scene.config.targets.dot_diameter_m == pytest.approx(0.008)
    assert set(t.face) <= {"wall_x_min", "wall_x_max", "wall_y_min", "wall_y_max", "floor"}
    assert "floor" in t.face
    # On the face's plane, inside the room, normal into the room.
    for j in range(len(t)):
        inward = t.normal[j]
        axis = int(np.flatnonzero(inward)[0])
        bound = room.lower_m[axis] if inward[axis] > 0 else room.upper_m[axis]
        assert t.centre_m[j, axis] == pytest.approx(bound, abs=1e-12)
    assert (t.centre_m > room.lower_m - 1e-9).all() and (t.centre_m < room.upper_m + 1e-9).all()
    # Board frames: u, v orthonormal in the face; not all upright (random rotation).
    assert np.allclose(np.einsum("ij,ij->i", t.u_axis, t.v_axis), 0.0)
    assert np.allclose(np.cross(t.u_axis, t.v_axis), t.normal)
    assert len({tuple(np.round(v, 6)) for v in t.v_axis}) == 8


def test_boards_csv_is_the_truth_up_to_each_sheets_pose(sheet_block):
    out, scene = sheet_block
    layout = read_boards(out / "boards.csv")
    truth = io.read_reference(out / "truth" / "reference.csv")
    assert not (out / "reference.csv").exists()
    index = truth.index()
    assert len(layout.names) == 8 and all(len(layout.of(b)[0]) >= 40 for b in layout.names)
    for name in layout.names:
        ids, xyz = layout.of(name)
        room_xyz = truth.xyz_m[[index[p] for p in ids]]
        s, rot, shift = similarity_transform(xyz, room_xyz)
        assert s == pytest.approx(1.0, abs=1e-12)
        assert np.abs(xyz @ rot.T + shift - room_xyz).max() < 1e-12
    run = yaml.safe_load((out / "config.yaml").read_text(encoding="utf-8"))
    assert run["input"]["boards"] == "boards.csv" and "reference" not in run["input"]
    assert run["targets"]["dot_diameter_m"] == pytest.approx(0.008)


def test_the_sheet_block_calibrates_on_its_boards(sheet_block):
    out, scene = sheet_block
    truth_obs = io.read_observations(out / "truth" / "observations.csv")
    rng = np.random.default_rng(0)
    noisy = io.Observations(truth_obs.images, truth_obs.ids,
                            truth_obs.uv_px + rng.normal(0, 0.05, truth_obs.uv_px.shape),
                            truth_obs.sigma_px, {})
    cfg = load(out / "config.yaml")
    camera = dataclasses.replace(cfg.camera, c_mm=1.2 * float(scene.params[0]))
    adjustment = dataclasses.replace(cfg.adjustment, sigma_px=0.05)
    result = adjust_on_boards(noisy, read_boards(out / "boards.csv"), camera, adjustment)
    data = result.results.to_json()
    for k, name in enumerate(PARAM_NAMES):
        entry = data["interior"]["common"][name]
        assert abs(entry["value"] - scene.params[k]) < 4 * entry["std"], name
    assert data["scale"] == "boards"


def test_coded_targets_are_painted_before_the_dots_beside_them(sheet_block):
    from pipeline.synth.render import full_window, target_boxes

    _, scene = sheet_block
    boxes = target_boxes(scene, 1, full_window(scene))
    coded = scene.targets.coded[[b[0] for b in boxes]]
    assert coded.any() and (~coded).any()
    assert not (np.diff(coded.astype(int)) > 0).any()  # no coded target after a dot
