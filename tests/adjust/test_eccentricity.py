"""Eccentricity correction after the bundle: target normals, corrections against the truth
of the synthetic room (its faces know the normals), and a rendered block's centres."""

import dataclasses

import numpy as np
import pytest

from pipeline import config, io
from pipeline.adjust.eccentricity import (
    adjust_block,
    adjust_with_eccentricity,
    corrected_observations,
    eccentricity_offsets,
    enabled,
    with_eccentricity,
)
from pipeline.adjust.engine import adjust
from pipeline.adjust.target_planes import TargetNormals, target_normals
from pipeline.camera.eccentricity import eccentricity_object_mm, mm_to_px_offset
from pipeline.errors import ConfigError
from pipeline.results import Results
from pipeline.synth import build_scene, synth_config, truth_observations
from pipeline.synth.block import render_image, write_truth
from pipeline.synth.sensor import image_path, write_image
from pipeline.workflow.measure import detect_to_folder

SETTINGS = config.AdjustmentConfig()
ROOM = {"camera": {"width_px": 4500, "height_px": 3000, "pixel_size_mm": 0.008}}


def _geometry(scene, obs):
    """Per observation: target index, truth exterior and parameters, camera centre."""
    names = list(scene.image_names)
    image = np.array([names.index(i) for i in obs.images])
    index = {pid: k for k, pid in enumerate(scene.targets.ids)}
    target = np.array([index[p] for p in obs.ids])
    exterior = np.array([scene.stations[a].exterior for a in image])
    return target, exterior, scene.image_params[image], exterior[:, :3]


def _true_offsets_px(scene, obs, diameter_m):
    target, exterior, params, _ = _geometry(scene, obs)
    t = scene.targets
    offset, valid = eccentricity_object_mm(scene.config.camera.model, t.centre_m[target],
                                           t.normal[target], diameter_m / 2, exterior, params)
    assert valid.all()
    return mm_to_px_offset(offset, scene.config.camera.pixel_size_mm)


@pytest.fixture(scope="module")
def room():
    scene = build_scene(synth_config(ROOM))
    return scene, truth_observations(scene)


def _camera_cfg(scene):
    cam = scene.config.camera
    return config.CameraConfig(cam.width_px, cam.height_px, cam.pixel_size_mm, cam.model, 8.0)


def _reference(scene):
    t = scene.targets
    return io.Reference(t.ids, t.centre_m, np.full_like(t.centre_m, np.nan), t.roles)


def test_normals_of_the_room_from_its_points(room):
    scene, obs = room
    target, _, _, centres = _geometry(scene, obs)
    normals = target_normals(scene.targets.centre_m, target, centres, 0.005)
    angle = np.degrees(np.arccos(np.clip((normals.normal * scene.targets.normal).sum(1), -1, 1)))
    assert normals.from_plane.mean() > 0.95
    assert angle[normals.from_plane].max() < 0.01


def test_normals_fall_back_to_the_cameras_off_a_plane():
    # Points on a sphere around the camera: no three neighbours with a fourth on their plane.
    rng = np.random.default_rng(1)
    v = rng.normal(size=(40, 3))
    points = 2.0 * v / np.linalg.norm(v, axis=1, keepdims=True)
    obs_point = np.repeat(np.arange(40), 2)
    centres = rng.normal(scale=0.05, size=(80, 3))
    normals = target_normals(points, obs_point, centres, 0.002)
    assert not normals.from_plane.any()
    towards = -points / 2.0
    assert np.abs((normals.normal * towards).sum(1)).min() > 0.99


def test_bundle_recovers_disc_centres_from_centroids(room):
    """Observations as an ideal detector measures them (the centroid of the disc image): the
    corrected bundle puts them back on the exact projections of the disc centres."""
    scene, exact = room
    d = 0.04
    bias = _true_offsets_px(scene, exact, d)
    measured = dataclasses.replace(exact, uv_px=exact.uv_px + bias)
    reference, camera = _reference(scene), _camera_cfg(scene)
    result, corr = adjust_with_eccentricity(measured, reference, camera, SETTINGS, d)
    assert corr.corrected.all() and corr.rounds >= 1 and corr.change_px < 1e-3
    assert np.abs(corr.offsets_px - bias).max() < 2e-3
    assert np.sqrt(np.mean((corr.offsets_px - bias) ** 2)) < 2e-4
    written = with_eccentricity(result, corr).to_json()
    assert Results.from_json(written).eccentricity == written["eccentricity"]  # read back
    summary = written["eccentricity"]
    assert summary["n"] == len(exact) and abs(summary["rms_px"] - np.sqrt(
        np.mean(np.sum(bias**2, 1)))) < 1e-3
    assert result.sigma0_px < 0.1 * SETTINGS.sigma_px  # no systematic error left
    # The truth's diameter_px are those of the scene's 20 mm discs, not of the 40 mm assumed.
    assert abs(corr.measured_diameter_m - scene.config.targets.dot_diameter_m) < 0.001
    assert "disc images measure 0.02" in corr.warning()
    truth_c = scene.params[0]
    assert abs(result.camera_params(scene.image_names[0])[0] - truth_c) < 2e-5
    # A target without a local plane has no normal: it is left as measured.
    normals = target_normals(result.state.points, result.layout.obs_point,
                             result.state.centre[result.layout.obs_image], 0.01)
    off_plane = np.arange(result.layout.n_points) % 3 == 0
    normals = TargetNormals(normals.normal, normals.from_plane & ~off_plane)
    offsets, valid, _, _ = eccentricity_offsets(result, measured, d, normals)
    left = np.isin(measured.ids, np.array(result.layout.point_ids)[off_plane])
    assert left.any() and not valid[left].any() and not offsets[left].any()
    assert valid[~left].all()


def test_off_and_resection_leave_the_observations(room):
    targets = config.TargetsConfig()
    assert enabled(targets, SETTINGS)
    assert not enabled(dataclasses.replace(targets, eccentricity="off"), SETTINGS)
    assert not enabled(targets, dataclasses.replace(SETTINGS, mode="resection"))
    scene, exact = room
    result, corr, used = adjust_block(exact, _reference(scene), _camera_cfg(scene), SETTINGS,
                                      dataclasses.replace(targets, eccentricity="off"))
    assert corr is None and used is exact
    assert "eccentricity" not in with_eccentricity(result, corr).to_json()


def test_config_key_is_checked(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("targets: {eccentricity: on}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="targets.eccentricity"):
        config.load(path)


# 900 x 600 px (the paper's sensor at a fifth of its resolution) with 120 mm discs: disc
# images of 4-25 px as on the full-size block, eccentricities five times larger. No coded
# targets: the discs are measured guided by their approximate (here: exact) positions.
RENDERED = {"camera": {"width_px": 900, "height_px": 600, "pixel_size_mm": 0.04},
            "targets": {"dot_diameter_m": 0.12},
            "layout": {"n_targets": 80, "ring_step_deg": 10.0, "gap": 0.5,
                       "coded_max_incidence_deg": -1},
            "render": {"supersample": 4}, "jobs": 1}


def test_correction_improves_rendered_centres(tmp_path):
    cfg = synth_config(RENDERED)
    scene = build_scene(cfg)
    write_truth(scene, tmp_path)
    for k in (0, 1, 4, 7):
        write_image(image_path(tmp_path / "images", scene.image_names[k], cfg.render),
                    render_image(scene, k, jobs=1), cfg.render)
    run = config.load(tmp_path / "config.yaml")
    truth = io.read_observations(tmp_path / "truth" / "observations.csv")
    run = dataclasses.replace(run, jobs=1, input=dataclasses.replace(
        run.input, approximate=str(tmp_path / "truth" / "observations.csv")))
    detect_to_folder(run, tmp_path / "det", progress=False)
    obs = io.read_observations(tmp_path / "det" / "observations.csv")
    key = {pair: k for k, pair in enumerate(zip(truth.images, truth.ids))}
    error = obs.uv_px - truth.uv_px[[key[pair] for pair in zip(obs.images, obs.ids)]]
    bias = _true_offsets_px(scene, obs, 0.12)
    result, corr, _ = adjust_block(obs, io.read_reference(tmp_path / "reference.csv"),
                                   run.camera, run.adjustment, run.targets)
    assert corr.corrected.mean() > 0.99

    def rms(v):
        return float(np.sqrt(np.mean(np.sum(v**2, 1))))

    # The detector's disc sizes confirm the configured diameter; a wrong one is a warning.
    assert abs(corr.measured_diameter_m / 0.12 - 1) < 0.05 and corr.warning() is None
    wrong = dataclasses.replace(corr, diameter_m=0.08)
    assert "targets.dot_diameter_m is 0.08 m but the disc images measure 0.1" in wrong.warning()
    assert wrong.warning() in with_eccentricity(result, wrong).to_json()["warnings"]
    # The correction from the adjusted geometry is the true eccentricity ...
    assert rms(corr.offsets_px - bias) < 0.1 * rms(bias)
    # ... and the detector's centres, corrected, come closer to the disc centres' images
    # (those the adjustment kept: discs cut by the image circle at 90 degrees are outliers).
    used = result.used
    assert used.mean() > 0.97 and rms(bias[used]) > 0.04
    assert rms(error[used] - corr.offsets_px[used]) < 0.6 * rms(error[used])


def test_normals_of_a_subset_are_those_of_the_whole(room):
    scene, obs = room
    target, _, _, centres = _geometry(scene, obs)
    whole = target_normals(scene.targets.centre_m, target, centres, 0.005)
    only = np.arange(0, len(scene.targets.ids), 7)
    part = target_normals(scene.targets.centre_m, target, centres, 0.005, only=only)
    assert np.array_equal(part.from_plane[only], whole.from_plane[only])
    assert np.allclose(part.normal[only], whole.normal[only])
    rest = np.setdiff1d(np.arange(len(scene.targets.ids)), only)
    assert not part.from_plane[rest].any()


def test_the_second_adjustment_keeps_the_first_ones_outlier_decisions(room):
    """Gross errors removed by data snooping before the correction stay removed, reported
    once, and the corrected adjustment equals one that snoops the corrected observations
    from scratch."""
    scene, exact = room
    d = 0.04
    rng = np.random.default_rng(2)
    measured = dataclasses.replace(exact, uv_px=exact.uv_px + _true_offsets_px(scene, exact, d)
                                   + rng.normal(0, 0.02, exact.uv_px.shape))
    gross = rng.choice(len(exact), 6, replace=False)
    measured.uv_px[gross] += rng.choice([-1, 1], (6, 2)) * 3.0
    reference, camera = _reference(scene), _camera_cfg(scene)
    first = adjust(measured, reference, camera, SETTINGS)
    assert len(first.outliers) >= 6
    result, corr = adjust_with_eccentricity(measured, reference, camera, SETTINGS, d,
                                            first=first)
    assert result.outliers[:len(first.outliers)] == first.outliers
    assert len(set(result.removed)) == len(result.removed)
    assert result.n_input == len(measured) and not result.used[gross].any()
    assert result.used.sum() == len(measured) - len(result.outliers)
    scratch = adjust(corrected_observations(measured, corr.offsets_px), reference, camera,
                     SETTINGS)
    assert set(scratch.removed) == set(result.removed)
    assert abs(scratch.sigma0_px - result.sigma0_px) < 1e-6
    c = [r.camera_params(scene.image_names[0]) for r in (scratch, result)]
    assert np.allclose(c[0], c[1], atol=1e-6)
