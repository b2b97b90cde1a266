"""Discs partly hidden or clipped (a face edge, the sheet edge, the image circle) are flagged
with a reason, never measured with a biased centre; the sensor noise outside a fisheye's
image circle makes no candidates."""

import cv2
import numpy as np
import pytest

from pipeline.config import TargetsConfig
from pipeline.detect.detector import detect
from pipeline.detect.imageio import from_array, linear_to_srgb8
from pipeline.match.guided import guide
from tests.detect.disc_render import homography, render

CFG = dict(max_diameter_px=30.0)


def img_linear(img8):
    return from_array(img8).data


def clipped_scene(rng, diameter_px, cut, level, polarity):
    """One disc with a half-plane of `level` beyond an edge at `cut` radii from its centre,
    and a whole disc of the same size beside it; returns 8-bit image and both centres."""
    size = (260, 420)
    centres = np.array([[120.0, 130.0], [300.0, 130.0]]) + rng.uniform(-0.5, 0.5, (2, 2))
    targets = [(homography(c, diameter_px, rng.uniform(0, 40), rng.uniform(0, 180)), None)
               for c in centres]
    img = render(size, targets, blur_px=0, noise=0, srgb=False, rng=rng, polarity=polarity,
                 supersample=6)
    ys, xs = np.mgrid[0:size[0], 0:size[1]]
    angle = rng.uniform(0, 2 * np.pi)
    dist = (xs - centres[0, 0]) * np.cos(angle) + (ys - centres[0, 1]) * np.sin(angle)
    # The edge stops short of the second disc; it runs on to the image border.
    cover = np.clip(dist - cut * diameter_px / 2 + 0.5, 0, 1) * (xs < 210)
    img = img * (1 - cover) + level * cover
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.6)
    img = np.clip(img + rng.normal(0, 0.005, img.shape), 0, 1)
    return linear_to_srgb8(img), centres


CASES = [  # polarity, surface beyond the edge
    ("bright", 0.0),    # the black outside a fisheye's image circle
    ("bright", 0.5),    # a wall in front of the target (a face edge)
    ("dark", 0.12),     # the wooden floor beyond the sheet's edge
    ("dark", 0.0),      # the image circle
]


@pytest.mark.parametrize("polarity, level", CASES)
@pytest.mark.parametrize("diameter_px", [10.0, 24.0])
def test_partly_hidden_disc_is_flagged_not_biased(polarity, level, diameter_px):
    rng = np.random.default_rng(int(diameter_px * 10 + level * 100) + len(polarity))
    cfg = TargetsConfig(polarity=polarity, **CFG)
    for cut in (-0.3, 0.2, 0.6, 0.9):
        img, centres = clipped_scene(rng, diameter_px, cut, level, polarity)
        det = detect(img, cfg, markers=False)
        err = np.hypot(*(det.uv_px[None] - centres[:, None]).transpose(2, 0, 1)).min(1) \
            if det.accepted else np.full(2, np.inf)
        assert err[1] < 0.05, "the whole disc beside it is measured"
        assert err[0] > 2.0 or err[0] < 0.15, (cut, err[0])
        if cut < 0:
            continue  # more than half hidden: guided, its sliver may pass (docs/detection.md)
        # Listed (input.approximate), the hidden disc is measured unbiased or reported.
        listed = guide(det, ["hidden", "whole"], centres, img_linear(img), None, cfg)
        found = dict(listed.found)
        assert np.hypot(*(found["whole"].uv_px - centres[1])) < 0.05
        if "hidden" in found:
            assert np.hypot(*(found["hidden"].uv_px - centres[0])) < 0.15, cut
        else:
            assert listed.missing[0][0] == "hidden" and listed.missing[0][1]


def test_noise_outside_the_image_circle_makes_no_candidates():
    rng = np.random.default_rng(31)
    size = (700, 900)
    targets = [(homography((450 + 150 * np.cos(a), 350 + 150 * np.sin(a)), 12.0), None)
               for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    img = render(size, targets, srgb=False, rng=rng, supersample=4)
    ys, xs = np.mgrid[0:size[0], 0:size[1]]
    outside = np.hypot(xs - 450, ys - 350) > 300
    # Dark current and read noise where no light falls, as a sensor larger than the image
    # circle shows it.
    img = np.where(outside, 0.006 + 0.006 * rng.normal(0, 1, img.shape), img)
    det = detect(linear_to_srgb8(np.clip(img, 0, 1)), TargetsConfig(), markers=False)
    truth = np.array([t[0][:2, 2] for t in targets])
    err = np.hypot(*(det.uv_px[None] - truth[:, None]).transpose(2, 0, 1)).min(1)
    assert np.all(err < 0.05)
    rejected = np.array([r.centre for r in det.rejected]).reshape(-1, 2)
    assert not np.any(np.hypot(rejected[:, 0] - 450, rejected[:, 1] - 350) > 310)
