"""Identification against known truth: points in a room seen by the paper's fisheye, measured
with noise, identified with the nominal (distortion-free) camera."""

import numpy as np
import pytest

from pipeline.camera import PAPER_LENS, Camera, gon_to_rad, project_object
from pipeline.config import TargetsConfig
from pipeline.io import Reference
from pipeline.match.identify import identify

PAPER = PAPER_LENS


def room_points(rng, n=400):
    """Random points on the walls and ceiling of a 6 x 5 x 3 m room."""
    lower, upper = np.array([-3.0, -2.5, 0.0]), np.array([3.0, 2.5, 3.0])
    pts = rng.uniform(lower, upper, (n, 3))
    face = rng.integers(0, 5, n)
    for k, (axis, bound) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1), (2, 1)]):
        pts[face == k, axis] = (lower, upper)[bound][axis]
    return pts


def scene(seed, n=400, coded_fraction=0.4, noise_px=0.02):
    rng = np.random.default_rng(seed)
    xyz = room_points(rng, n)
    ids = tuple(str(i) if i < n * coded_fraction else f"P{i}" for i in range(n))
    ref = Reference(ids, xyz, np.full((n, 3), np.nan), ("control",) * n)
    truth = Camera.from_parameters("equisolid", 4500, 3000, 0.008, PAPER)
    exterior = np.array([0.2, -0.3, 1.4, gon_to_rad(200.0) + 0.1, 0.05, 0.7])
    xy, valid = project_object("equisolid", xyz, exterior, truth.params)
    uv = truth.mm_to_px(xy)
    seen = np.flatnonzero(valid & truth.on_sensor(uv))
    uv_meas = uv[seen] + rng.normal(0, noise_px, (len(seen), 2))
    markers = [int(ids[k]) if not ids[k].startswith("P") else None for k in seen]
    nominal = Camera.from_parameters("equisolid", 4500, 3000, 0.008, {"c": 8.0})
    return ref, seen, uv_meas, markers, nominal, rng


def test_all_identified_without_error_despite_misread_markers():
    ref, seen, uv, markers, nominal, rng = scene(1)
    coded = [i for i, m in enumerate(markers) if m is not None]
    # Misread about 1 in 20 markers as another existing id, and drop 10 % of marker reads.
    wrong = coded[::20]
    for i in wrong:
        markers[i] = (markers[i] + 7) % 160
    for i in coded[5::10]:
        markers[i] = None
    result = identify(uv, markers, ref, nominal, TargetsConfig(), rng=rng)
    assert result.ok, result.message
    truth_ids = [ref.ids[k] for k in seen]
    got = [(i, t) for i, t in enumerate(result.ids) if t is not None]
    assert all(truth_ids[i] == t for i, t in got), "a wrong id was assigned"
    assert len(got) >= 0.98 * len(seen)
    for i in wrong:
        # A misread disc loses its marker id but is still matched as a disc by its position.
        assert result.ids[i] in (truth_ids[i], None)
    assert result.rms_px < 0.5


def test_too_few_coded_targets_is_reported():
    ref, seen, uv, markers, nominal, rng = scene(2)
    kept = 0
    for i, m in enumerate(markers):
        if m is not None:
            kept += 1
            if kept > 3:
                markers[i] = None
    result = identify(uv, markers, ref, nominal, TargetsConfig(), rng=rng)
    assert not result.ok
    assert "only 3 coded targets" in result.message
    assert all(t is None for t in result.ids)


@pytest.mark.parametrize("offset_px", [0.0, 1.5])
def test_ambiguous_pair_is_refused(offset_px):
    ref, seen, uv, markers, nominal, rng = scene(3)
    # A spurious disc next to an uncoded target: the closer of the two may match, never both.
    target = next(i for i, m in enumerate(markers) if m is None)
    uv2 = np.vstack([uv, uv[target] + [offset_px + 0.4, 0.0]])
    result = identify(uv2, markers + [None], ref, nominal, TargetsConfig(), rng=rng)
    assert result.ok
    assert result.ids[-1] is None or result.ids[target] is None
    assert result.ids[-1] != result.ids[target] or result.ids[-1] is None
