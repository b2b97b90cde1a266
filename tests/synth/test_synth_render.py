"""Rendered images against the scene's truth: disc centroids, markers, determinism, optics."""

import dataclasses

import cv2
import numpy as np
import pytest

from pipeline.camera import object_to_camera
from pipeline.synth import build_scene, render_image, render_linear, synth_config, to_linear
from pipeline.synth.sensor import image_path, write_image
from pipeline.synth.texture import BLACK
from pipeline.synth.truth import truth_observations
from tests.synth.small import SMALL, TINY

CENTRE_WINDOW = (1850, 1100, 800, 800)  # full-resolution crop around the principal point


def _centroids(linear, obs, window, background, max_incidence=180.0):
    """Intensity centroids of the discs of `obs` inside window: {id: (du, dv)} vs truth."""
    col0, row0, n_cols, n_rows = window
    rows, cols = np.mgrid[0:n_rows, 0:n_cols]
    out = {}
    for k in range(len(obs)):
        u, v = obs.uv_px[k] - (col0, row0)
        radius = float(obs.extra["diameter_px"][k]) / 2 + 2.5
        inside = np.hypot(cols - u, rows - v) <= radius
        if float(obs.extra["incidence_deg"][k]) > max_incidence or \
                not (radius < u < n_cols - radius and radius < v < n_rows - radius):
            continue
        w = np.where(inside, np.clip(linear - background, 0, None), 0.0)
        out[obs.ids[k]] = ((w * cols).sum() / w.sum() - u, (w * rows).sum() / w.sum() - v)
    return out


@pytest.fixture(scope="module")
def ideal_scene():
    return build_scene(synth_config({"render": {"noise": False, "bit_depth": 16},
                                     "stations": {"convergent": False}}))


def test_near_axis_disc_centroids_match_truth(ideal_scene):
    image = render_image(ideal_scene, 0, window=CENTRE_WINDOW)
    green = to_linear(image[..., 1])
    obs = truth_observations(ideal_scene)
    black = BLACK * ideal_scene.config.render.exposure / 0.9
    errors = _centroids(green, obs.subset(np.array(obs.images) == "img_00"), CENTRE_WINDOW,
                        black, max_incidence=30.0)
    assert len(errors) >= 10
    assert np.abs(np.array(list(errors.values()))).max() < 0.05


def test_inner_markers_are_read_by_aruco(ideal_scene):
    window = (1550, 900, 1400, 1000)
    scene = build_scene(synth_config({"render": {"noise": False},
                                      "stations": {"convergent": False}}))
    gray = cv2.cvtColor(render_image(scene, 0, window=window), cv2.COLOR_RGB2GRAY)
    detector = cv2.aruco.ArucoDetector(scene.texture.dictionary, cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(gray)
    found = {int(i): c[0].mean(axis=0) for i, c in zip(ids.ravel(), corners)}
    t, d = scene.targets, scene.config.targets.dot_diameter_m
    centres = t.centre_m - scene.config.targets.marker_offset * d * t.v_axis
    uv, ok = scene.camera(0).project_px(object_to_camera(centres, scene.stations[0].exterior))
    local = uv - window[:2]
    inside = ok & t.coded & np.all((local > 80) & (local < np.array(window[2:]) - 80), axis=1)
    assert inside.sum() >= 8
    for j in np.flatnonzero(inside):
        assert t.marker_id[j] in found, f"marker {t.marker_id[j]} not read"
        assert np.linalg.norm(found[t.marker_id[j]] - local[j]) < 1.0
    assert set(found) <= set(t.marker_id[t.coded])  # nothing misread


def test_same_seed_same_bytes(tiny_block, tmp_path):
    scene = build_scene(synth_config(TINY))
    image = render_image(scene, 3, jobs=2)  # the block was rendered in one process
    path = write_image(image_path(tmp_path, "img_03", scene.config.render), image,
                       scene.config.render)
    assert path.read_bytes() == (tiny_block / "images" / "img_03.png").read_bytes()
    other = build_scene(synth_config({**TINY, "seed": 2}))
    assert not np.array_equal(render_image(other, 3), image)


def test_dark_beyond_the_image_circle_and_lit_inside():
    scene = build_scene(synth_config({**SMALL, "render": {"noise": False}}))
    image = render_image(scene, 0)
    assert image[:5, :5].max() == 0 and image[-5:, -5:].max() == 0
    assert image[300, 450].min() > 100  # wall near the axis
    incidence = np.degrees(np.arccos(-scene.camera(0).unproject_px([[0.0, 300.0]])[0][0, 2]))
    assert incidence > 90  # the left edge of the sensor lies beyond the 180-degree circle


def test_red_and_blue_are_scaled_in_c_only():
    cfg = synth_config({"render": {"noise": False, "blur_sigma_px": 0.0,
                                   "chromatic_aberration": 2e-3},
                        "stations": {"convergent": False}})
    scene = build_scene(cfg)
    obs = truth_observations(scene)
    obs = obs.subset((np.array(obs.images) == "img_00")
                     & (np.abs(np.array(obs.extra["incidence_deg"], float) - 45) < 3))
    obs = obs.subset(np.arange(len(obs)) == 0)
    green = obs.uv_px[0]
    window = (int(green[0]) - 60, int(green[1]) - 60, 120, 120)
    radiance = render_linear(scene, 0, window=window)
    cam = scene.camera(0)
    outward = green - cam.mm_to_px(cam.params[1:3])
    radial = outward / np.linalg.norm(outward)
    point = object_to_camera(scene.targets.centre_m[scene.targets.ids.index(obs.ids[0])],
                             scene.stations[0].exterior)
    shifts = []
    for ch, name in enumerate(("red", "green", "blue")):
        truth = scene.camera(0, name).project_px(point)[0]
        shifts.append(np.dot(truth - green, radial))
        at_truth = dataclasses.replace(obs, uv_px=truth[None])
        err = _centroids(radiance[..., ch], at_truth, window, BLACK)[obs.ids[0]]
        assert np.linalg.norm(err) < 0.05, name
    # c * (1 + 2e-3) moves a point at r = 6 mm outward by about 12 um = 1.5 px
    assert shifts[0] > 1.0 and abs(shifts[1]) < 1e-9 and shifts[2] < -1.0


def test_bit_depths_and_formats_agree(tmp_path):
    linear = {}
    for depth, fmt in ((8, "png"), (16, "tiff"), (8, "jpg")):
        cfg = synth_config({**TINY, "render": {"noise": False, "bit_depth": depth,
                                               "format": fmt}})
        scene = build_scene(cfg)
        image = render_image(scene, 0)
        path = write_image(image_path(tmp_path, f"img_{fmt}", cfg.render), image, cfg.render)
        back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]
        if fmt != "jpg":
            assert np.array_equal(back, image)
        linear[fmt] = to_linear(back)
    assert np.abs(linear["png"] - linear["tiff"]).max() < 0.01
    assert np.abs(linear["jpg"] - linear["tiff"]).mean() < 0.01


def test_noise_is_poisson_gaussian():
    from pipeline.synth.sensor import expose

    cfg = synth_config({"render": {"blur_sigma_px": 0.0, "full_well_e": 10000.0,
                                   "read_noise_e": 20.0, "exposure": 0.9}})
    for level in (0.5, 0.004):  # 5000 e- (Gaussian limit) and 40 e- (exact Poisson)
        flat = np.full((200, 200, 3), level, np.float32)  # exposure 0.9 / white 0.9 = 1
        signal = expose(flat, cfg.render, np.random.default_rng(5)).astype(float) * 1e4
        assert abs(signal.mean() - level * 1e4) < 0.5 + 0.01 * level * 1e4
        assert signal.std() == pytest.approx(np.sqrt(level * 1e4 + 400.0), rel=0.03)


def test_window_is_a_crop_of_the_full_image():
    scene = build_scene(synth_config({**TINY, "render": {"noise": False, "blur_sigma_px": 0}}))
    full = render_linear(scene, 2)
    assert np.array_equal(render_linear(scene, 2, window=(100, 50, 200, 120)),
                          full[50:170, 100:300])
    with pytest.raises(ValueError, match="within"):
        render_linear(scene, 2, window=(400, 0, 100, 100))


@pytest.mark.parametrize("camera", [{"model": m} for m in
                                    ("equidistant", "orthographic", "perspective",
                                     "stereographic")]
                         + [{"model": "equidistant", "field_of_view_deg": 190.0},
                            {"model": "equisolid", "drift": True}])
def test_discs_render_where_the_truth_says_for_every_variant(camera):
    scene = build_scene(synth_config({"camera": camera,
                                      "render": {"noise": False, "bit_depth": 16}}))
    obs = truth_observations(scene)
    diameter = np.array(obs.extra["diameter_px"], float)
    picks = np.flatnonzero((np.array(obs.images) == "img_04") & (diameter > 8))[::7][:6]
    assert len(picks) >= 4
    for k in picks:
        u, v = obs.uv_px[k]
        half = int(diameter[k]) + 4
        window = (int(u) - half, int(v) - half, 2 * half + 1, 2 * half + 1)
        green = render_linear(scene, 4, window=window)[..., 1]
        one = obs.subset(np.arange(len(obs)) == k)
        err = _centroids(green, one, window, BLACK, max_incidence=180.0)[obs.ids[k]]
        # Intensity centroids carry the projection's eccentricity and the distortion gradient
        # (up to ~0.1 px for the compressed discs of orthographic and perspective views); a
        # misplaced texture or wrong truth is off by whole pixels.
        assert np.linalg.norm(err) < 0.15, (obs.ids[k], err)


def test_beyond_the_distortion_fold_is_dark_and_unobserved():
    scene = build_scene(synth_config({**SMALL, "camera": {**SMALL["camera"],
                                                          "model": "perspective"},
                                      "render": {"noise": False}}))
    assert 12.0 < scene.fold_radius_mm < 21.6  # inside the sensor's corners
    image = render_linear(scene, 0)
    assert image[:3, :3].max() == 0 and image[300, 450].min() > 0.2
    obs = truth_observations(scene)
    cam = scene.camera(0)
    radius = np.linalg.norm(cam.px_to_mm(obs.uv_px) - cam.params[1:3], axis=-1)
    assert radius.max() < scene.fold_radius_mm * 1.05
