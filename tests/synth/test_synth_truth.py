"""The block's files against an independent projection of its own reference and camera."""

import csv
import json

import numpy as np

from pipeline import config
from pipeline.camera import (
    PARAM_NAMES,
    gon_to_rad,
    image_mm_to_pixel,
    incidence_angle,
    object_to_camera,
    parameter_vector,
    project_object,
)
from pipeline.io import read_observations, read_reference
from pipeline.synth import build_scene, synth_config, truth_observations
from tests.synth.small import TINY


def _independent_projection(block):
    cam = json.loads((block / "truth" / "camera.json").read_text())
    ref = read_reference(block / "reference.csv")
    with open(block / "truth" / "targets.csv", newline="") as handle:
        normals = {r["id"]: np.array([float(r[k]) for k in ("nX", "nY", "nZ")])
                   for r in csv.DictReader(handle)}
    normal = np.array([normals[i] for i in ref.ids])
    expected = {}
    for name, image in cam["images"].items():
        params = parameter_vector({**cam["parameters"], **image.get("parameters", {})})
        position = np.array([image["X0"], image["Y0"], image["Z0"]])
        angles = gon_to_rad([image["omega"], image["phi"], image["kappa"]])
        exterior = np.concatenate([position, angles])
        xy, valid = project_object(cam["model"], ref.xyz_m, exterior, params)
        uv = image_mm_to_pixel(xy, cam["width_px"], cam["height_px"], cam["pixel_size_mm"])
        on = ((uv >= -0.5) & (uv <= [cam["width_px"] - 0.5, cam["height_px"] - 0.5])).all(-1)
        alpha = np.degrees(incidence_angle(object_to_camera(ref.xyz_m, exterior)))
        facing = np.einsum("ij,ij->i", position - ref.xyz_m, normal) > 0
        keep = valid & on & facing & (alpha <= cam["field_of_view_deg"] / 2)
        for j in np.flatnonzero(keep):
            expected[(name, ref.ids[j])] = (uv[j], alpha[j])
    return expected


def test_truth_observations_equal_an_independent_projection(tiny_block):
    obs = read_observations(tiny_block / "truth" / "observations.csv")
    expected = _independent_projection(tiny_block)
    got = {(i, p): k for k, (i, p) in enumerate(zip(obs.images, obs.ids))}
    assert set(got) == set(expected)
    uv = np.array([obs.uv_px[got[key]] for key in expected])
    assert np.abs(uv - np.array([e[0] for e in expected.values()])).max() < 1e-9
    incidence = np.array([float(obs.extra["incidence_deg"][got[key]]) for key in expected])
    assert np.allclose(incidence, [e[1] for e in expected.values()], atol=1e-9)
    assert np.isnan(obs.sigma_px).all()  # su, sv left empty


def test_drifting_interior_orientation_is_written_per_image(tmp_path):
    from pipeline.synth.block import write_truth

    scene = build_scene(synth_config({**TINY, "camera": {**TINY["camera"], "drift": True}}))
    write_truth(scene, tmp_path)
    cam = json.loads((tmp_path / "truth" / "camera.json").read_text())
    per_image = np.array([[img["parameters"][n] for n in ("c", "x0", "y0")]
                          for img in cam["images"].values()])
    assert np.allclose(np.ptp(per_image, axis=0), [0.020, 0.020, 0.065])
    assert set(cam["parameters"]) == set(PARAM_NAMES)
    expected = _independent_projection(tmp_path)
    obs = read_observations(tmp_path / "truth" / "observations.csv")
    for k in range(len(obs)):
        assert np.abs(obs.uv_px[k] - expected[(obs.images[k], obs.ids[k])][0]).max() < 1e-9
    run = config.load(tmp_path / "config.yaml")
    assert run.adjustment.interior == "per_image_io"


def test_block_files_follow_the_spec(tiny_block):
    names = sorted(p.stem for p in (tiny_block / "images").glob("*.png"))
    assert names == [f"img_{i:02d}" for i in range(10)]
    ref = read_reference(tiny_block / "reference.csv")
    assert len(ref.ids) == 141 and np.isnan(ref.sigma_m).all()
    assert set(ref.roles) == {"control", "check"}
    run = config.load(tiny_block / "config.yaml")
    assert run.camera.width_px == 450 and run.camera.model == "equisolid"
    assert run.input.reference == str(tiny_block.resolve() / "reference.csv")
    assert run.input.images == str(tiny_block.resolve() / "images")
    cam = json.loads((tiny_block / "truth" / "camera.json").read_text())
    assert {"model", "width_px", "height_px", "pixel_size_mm", "parameters", "images"} <= set(cam)
    assert cam["images"]["img_00"]["omega"] == 200.0
    assert all("parameters" not in img for img in cam["images"].values())


def test_disc_diameters_match_the_imaging_scale():
    scene = build_scene(synth_config())
    obs = truth_observations(scene)
    k = obs.ids.index("0")  # the zenith disc of img_00, 1.65 m straight above
    distance = scene.room.upper_m[2] - scene.stations[0].position_m[2]
    expected = scene.params[0] * 0.020 / distance / 0.008  # c * angle / pixel
    assert abs(float(obs.extra["diameter_px"][k]) - expected) / expected < 0.01
