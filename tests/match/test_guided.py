"""Guided measurement (input.approximate) on rendered dark dots of very different sizes:
the start size comes from the neighbourhood, a guide off by up to the gate is re-centred,
and a guide with no disc under it is reported, never passed through as a measurement."""

import dataclasses

import numpy as np

from pipeline.config import TargetsConfig
from pipeline.detect.detector import detect
from pipeline.detect.imageio import from_array
from pipeline.match.guided import guide
from tests.detect.disc_render import homography, render

CFG = TargetsConfig(polarity="dark")


def test_small_far_dots_beside_large_ones_are_measured():
    rng = np.random.default_rng(21)
    targets, sizes = [], []
    for k in range(8):
        d = 32.0 if k % 2 == 0 else 7.0   # near and far dots of one sheet
        centre = np.array([45.0 + 80 * k, 60.0 + 90 * (k % 3)]) + rng.uniform(-0.5, 0.5, 2)
        targets.append((homography(centre, d, rng.uniform(0, 40), rng.uniform(0, 180)), None))
        sizes.append(d)
    img = from_array(render((300, 700), targets, rng=rng, polarity="dark", supersample=6))
    truth = np.array([t[0][:2, 2] for t in targets])
    # The detection saw only the large dots (as when the small ones are missed).
    det = detect(img, dataclasses.replace(CFG, min_diameter_px=20.0))
    assert len(det.accepted) == 4
    offset = rng.uniform(-1, 1, truth.shape)
    offset *= (0.9 * CFG.guide_gate_px / np.hypot(*offset.T))[:, None]   # 4.5 px off
    ids = [str(k) for k in range(len(truth))] + ["blank"]
    approx = np.vstack([truth + offset, [[620.0, 40.0]]])
    result = guide(det, ids, approx, img.data, None, CFG)
    found = dict(result.found)
    assert sorted(found) == ids[:-1]
    for k, uv in enumerate(truth):
        assert np.hypot(*(found[str(k)].uv_px - uv)) < 0.05, (k, sizes[k])
    assert [pid for pid, _ in result.missing] == ["blank"]
    assert "not found" in result.missing[0][1]
