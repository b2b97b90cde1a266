"""Synthetic room blocks: truth-consistent, held-out points kept apart, rays past 90 degrees
only where the lens has them, planar views that are rigid copies of the room faces."""

import numpy as np
import pytest

from bench.peers.scenario import (
    FACES,
    SCENARIOS,
    board_coordinates,
    face_frame,
    make_scenario,
    planar_views,
)
from pipeline.camera import object_to_camera


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_incidence_range_follows_the_field_of_view(name):
    s = make_scenario(name, 1)
    half = SCENARIOS[name].fov_deg / 2
    assert s.fit_incidence_deg.max() < half
    beyond = (s.fit_incidence_deg > 90.0).sum()
    assert (beyond > 50) if half > 90 else (beyond == 0)


def test_noise_and_exact_projection():
    s = make_scenario("equisolid 180", 2)
    cam = object_to_camera(s.points[s.fit_point], s.exteriors[s.fit_image])
    uv, ok = s.truth.project_px(cam)
    assert ok.all()
    res = s.fit_uv - uv
    assert res.std() == pytest.approx(0.1, rel=0.1) and abs(res.mean()) < 0.01
    held = object_to_camera(s.points[s.held_point], s.exteriors[s.held_image])
    assert np.allclose(s.truth.project_px(held)[0], s.held_uv, atol=1e-9)


def test_held_out_points_are_never_given_to_a_fit():
    s = make_scenario("equidistant 180", 0)
    held_ids = {s.point_ids[j] for j in np.flatnonzero(s.held_out)}
    assert 0.08 < len(held_ids) / len(s.points) < 0.25 and len(s.held_image) > 50
    assert not held_ids & set(s.observations.ids)
    assert not held_ids & set(s.reference.ids)
    assert set(s.observations.ids) <= set(s.reference.ids)


def test_face_frames_are_rotations_and_boards_are_flat():
    s = make_scenario("equisolid 190", 0)
    for k in range(len(FACES)):
        origin, frame = face_frame(k)
        assert np.allclose(frame.T @ frame, np.eye(3)) and np.linalg.det(frame) == pytest.approx(1)
        on_face = s.points[s.face == k]
        board = board_coordinates(on_face, k)
        assert np.allclose(board @ frame.T + origin, on_face)
    views, dropped = planar_views(s, max_incidence_deg=90.0)
    assert all(len(v.points) >= 8 and np.all(v.board_xyz[:, 2] == 0) for v in views)
    assert dropped["incidence"] == int((s.fit_incidence_deg >= 90.0).sum())
    assert sum(len(v.points) for v in views) + sum(dropped.values()) == len(s.fit_image)
