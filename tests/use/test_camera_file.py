"""Cameras load from results.json, a synth block's truth/camera.json and our camera file."""

import json

import numpy as np
import pytest

from pipeline.camera import gon_to_rad
from pipeline.errors import InputError
from pipeline.use.camera_file import load_camera, load_cameras
from tests.use.scenes import fisheye_camera, results_dict, write_results

CAMERA = fisheye_camera()


def test_results_json_gives_common_and_per_image_cameras(tmp_path):
    path = write_results(tmp_path / "results.json", CAMERA,
                         per_image={"img2": {"c": {"value": 8.1, "std": 0.01}}})
    common = load_camera(path)
    np.testing.assert_array_equal(common.params, CAMERA.params)
    assert (common.model, common.width_px, common.pixel_size_mm) == ("equisolid", 720, 0.05)
    own = load_camera(path, "img2")
    assert own.params[0] == 8.1
    np.testing.assert_array_equal(own.params[1:], CAMERA.params[1:])  # the rest is common
    np.testing.assert_array_equal(load_camera(path, "img3").params, CAMERA.params)


def test_synth_truth_camera_json_loads_with_poses(tmp_path):
    truth = {"model": "equisolid", "width_px": 720, "height_px": 480, "pixel_size_mm": 0.05,
             "parameters": CAMERA.parameter_dict(),
             "images": {"cam01": {"X0": 1.0, "Y0": 2.0, "Z0": 1.5, "omega": 200.0, "phi": 5.0,
                                  "kappa": -10.0, "parameters": {"c": 8.05}},
                        "cam02": {"X0": 0.0, "Y0": 0.0, "Z0": 1.0, "omega": 200.0, "phi": 0.0,
                                  "kappa": 0.0}}}
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(truth))
    cameras = load_cameras(path)
    assert cameras.for_image("cam01").params[0] == 8.05
    np.testing.assert_array_equal(cameras.for_image("cam02").params, CAMERA.params)
    np.testing.assert_allclose(cameras.exterior["cam01"],
                               np.r_[1.0, 2.0, 1.5, gon_to_rad([200.0, 5.0, -10.0])])


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["interior"]["common"].pop("A2"), "parameter 'A2' missing"),
    (lambda d: d["interior"]["common"].update(K1={"value": 0.0}), "unknown camera parameter"),
    (lambda d: d["camera"].update(model="fishy"), "unknown camera model 'fishy'"),
    (lambda d: d["camera"].pop("pixel_size_mm"), "missing key 'pixel_size_mm'"),
    (lambda d: d["interior"]["common"]["c"].update(value="8"), "interior.common.c"),
])
def test_bad_files_name_what_is_wrong(tmp_path, edit, message):
    data = results_dict(CAMERA)
    edit(data)
    path = tmp_path / "results.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        load_cameras(path)


def test_a_file_of_another_kind_is_rejected(tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"hello": 1}))
    with pytest.raises(InputError, match="missing key 'parameters'"):
        load_cameras(path)
