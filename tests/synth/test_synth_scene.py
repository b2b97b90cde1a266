import collections

import numpy as np
import pytest

from pipeline.camera import incidence_angle, object_to_camera
from pipeline.errors import ConfigError
from pipeline.synth import build_scene, synth_config
from pipeline.synth.scene import ALPHA_NUDGES_DEG, ring_counts
from pipeline.synth.truth import truth_observations


def test_layout_counts_ids_and_codes(default_scene):
    t = default_scene.targets
    assert len(t) == 141
    assert len(set(t.ids)) == 141
    coded = t.coded
    assert np.array_equal(coded, t.ring_deg <= 60.0)
    assert [int(i) for i, c in zip(t.ids, coded) if c] == list(t.marker_id[coded])
    assert min(int(i) for i, c in zip(t.ids, coded) if not c) >= 1000
    assert 0.07 <= t.roles.count("check") / len(t) <= 0.13


def test_rings_are_concentric_circles_of_incidence(default_scene):
    t, station = default_scene.targets, default_scene.stations[0]
    alpha = np.degrees(incidence_angle(object_to_camera(t.centre_m, station.exterior)))
    assert np.all(np.abs(alpha - t.ring_deg) <= max(map(abs, ALPHA_NUDGES_DEG)) + 1e-9)
    assert np.mean(np.abs(alpha - t.ring_deg) < 1e-9) > 0.8  # most sit on their nominal ring
    assert t.ring_deg.max() == 85.0


def test_targets_lie_wholly_on_one_face_without_overlap(default_scene):
    scene = default_scene
    t, d, tex = scene.targets, scene.config.targets.dot_diameter_m, scene.texture
    lo, hi = scene.room.lower_m, scene.room.upper_m
    boxes = []
    for j in range(len(t)):
        u_half, v_min, v_max = tex.extent(bool(t.coded[j]))
        corners = np.array([t.centre_m[j] + d * (a * t.u_axis[j] + b * t.v_axis[j])
                            for a in (-u_half, u_half) for b in (v_min, v_max)])
        axis = int(np.argmax(np.abs(t.normal[j])))
        on_plane = np.isclose(corners[:, axis], lo[axis]) | np.isclose(corners[:, axis], hi[axis])
        assert on_plane.all() and t.face[j] != "floor"
        others = [k for k in range(3) if k != axis]
        assert np.all(corners[:, others] >= lo[others] + d - 1e-12)
        assert np.all(corners[:, others] <= hi[others] - d + 1e-12)
        boxes.append((t.face[j], corners.min(0), corners.max(0)))
    for i, (fa, la, ua) in enumerate(boxes):
        for fb, lb, ub in boxes[i + 1:]:
            assert fa != fb or not (np.all(la < ub + d) and np.all(lb < ua + d))


def test_local_frames_follow_spec():
    scene = build_scene(synth_config())
    t = scene.targets
    assert np.allclose(np.cross(t.v_axis, t.normal), t.u_axis)
    walls = np.array([f.startswith("wall") for f in t.face])
    assert np.allclose(t.v_axis[walls], [0, 0, 1]) and np.allclose(t.v_axis[~walls], [0, 1, 0])
    centre = (scene.room.lower_m + scene.room.upper_m) / 2
    assert np.all(np.einsum("ij,ij->i", centre - t.centre_m, t.normal) > 0)  # into the room


def test_stations_and_coverage(default_scene):
    stations = default_scene.stations
    assert [s.name for s in stations] == [f"img_{i:02d}" for i in range(10)]
    assert np.allclose(stations[0].angles_gon, [200.0, 0.0, 0.0])
    assert np.allclose(stations[0].rotation @ [0, 0, -1], [0, 0, 1])  # looks up
    kappas = {round(float(s.angles_gon[2]) % 100, 6) for s in stations[1:]}
    assert len(kappas) > 1  # varied rolls, not one attitude
    obs = truth_observations(default_scene)
    seen = collections.Counter(obs.ids)
    assert np.mean([seen[i] >= 3 for i in default_scene.targets.ids]) > 0.9


@pytest.mark.parametrize("model", ["equidistant", "equisolid", "orthographic", "perspective",
                                   "stereographic"])
def test_every_projection_gives_a_usable_block(model):
    scene = build_scene(synth_config({"camera": {"model": model}}))
    obs = truth_observations(scene)
    seen = collections.Counter(obs.ids)
    assert np.mean([seen[i] >= 3 for i in scene.targets.ids]) > 0.8
    incidence = np.array(obs.extra["incidence_deg"], float)
    assert incidence.max() < (90.0 if model == "perspective" else 90.0 + 1e-9)


def test_190_degree_lens_sees_beyond_90_degrees():
    scene = build_scene(synth_config({"camera": {"model": "equidistant",
                                                 "field_of_view_deg": 190.0}}))
    incidence = np.array(truth_observations(scene).extra["incidence_deg"], float)
    assert 90.0 < incidence.max() <= 95.0
    # c is chosen so the 95-degree circle fits the sensor height
    assert scene.params[0] * np.radians(95.0) < 12.0


def test_drift_spans_the_configured_ranges():
    scene = build_scene(synth_config({"camera": {"drift": True}}))
    spans = np.ptp(scene.image_params[:, :3], axis=0)
    assert np.allclose(spans, [0.020, 0.020, 0.065])
    assert np.all(np.ptp(scene.image_params[:, 3:], axis=0) == 0)


def test_ring_counts_sum_to_target_count():
    for n in (1, 17, 141, 300):
        _, counts = ring_counts(synth_config({"layout": {"n_targets": n}}).layout)
        assert counts.sum() == n


def test_impossible_layouts_are_config_errors():
    with pytest.raises(ConfigError, match="cannot place"):
        build_scene(synth_config({"targets": {"dot_diameter_m": 0.08}}))
    with pytest.raises(ConfigError, match="first_uncoded_id"):
        build_scene(synth_config({"layout": {"first_uncoded_id": 10}}))
    with pytest.raises(ConfigError, match="layout.n_targett"):
        synth_config({"layout": {"n_targett": 3}})
