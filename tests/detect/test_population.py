"""The size test against the image's own disc population (pipeline/detect/population.py):
specks and print far smaller than the targets around them go, a target field whose disc
images shrink with distance (far, small discs beside nearer ones) stays."""

import numpy as np

from pipeline.config import TargetsConfig
from pipeline.detect.detector import detect
from pipeline.detect.population import too_small
from tests.detect.disc_render import homography, render


def _receding_wall():
    """A grid whose disc images shrink from 12 px to 3.5 px across it, like a wall seen at a
    slant: every disc a little smaller than its neighbour on one side."""
    u, v = np.meshgrid(np.arange(12) * 60.0, np.arange(6) * 60.0)
    uv = np.c_[u.ravel(), v.ravel()]
    return uv, 12.0 * (3.5 / 12.0) ** (uv[:, 0] / uv[:, 0].max())


def test_a_receding_field_is_kept_whole():
    uv, d = _receding_wall()
    small, pred = too_small(uv, d, np.zeros(len(uv), bool), 0.5)
    assert not small.any()
    assert np.all(d / pred > 0.75)


def test_a_cluster_of_specks_goes_and_coded_discs_stay():
    rng = np.random.default_rng(3)
    u, v = np.meshgrid(np.arange(8) * 100.0, np.arange(6) * 100.0)
    dots = np.c_[u.ravel(), v.ravel()]
    # Five specks of 4-7 px close together between the dots: in the first round they
    # predict each other a small size, only their smallest ones fall below half of it.
    specks = np.array([250.0, 250.0]) + rng.uniform(-30, 30, (5, 2))
    uv = np.r_[dots, specks]
    d = np.r_[rng.uniform(24, 28, len(dots)), [4.0, 4.5, 5.5, 6.5, 7.0]]
    none = np.zeros(len(uv), bool)
    small, _ = too_small(uv, d, none, 0.5)
    assert small.sum() == 5 and small[len(dots):].all()
    coded = none.copy()
    coded[-1] = True                          # a speck with a marker is a target
    small, _ = too_small(uv, d, coded, 0.5)
    assert small.sum() == 4 and not small[-1]
    assert not too_small(uv, d, none, 0.0)[0].any()  # 0: the test is off
    assert not too_small(uv[:3], d[:3], none[:3], 0.5)[0].any()  # too few discs to predict


def test_rendered_specks_on_a_dark_dot_sheet():
    rng = np.random.default_rng(11)
    centres = [np.array([60.0 + 110 * c, 60.0 + 110 * r]) + rng.uniform(-2, 2, 2)
               for r in range(3) for c in range(6)]
    dots = [(homography(c, 24.0, rng.uniform(0, 30), rng.uniform(0, 180)), None)
            for c in centres]
    # Print specks: small dark discs on the paper between the dots.
    speck_uv = [np.array([115.0 + 110 * c, 115.0]) for c in range(5)]
    specks = [(homography(c, 4.5), None) for c in speck_uv]
    img = render((340, 680), dots + specks, rng=rng, polarity="dark", supersample=4)

    def nearest(det, uv):
        return np.array([np.hypot(*(det.uv_px - p).T).min() for p in uv])

    det = detect(img, TargetsConfig(polarity="dark"))
    assert np.all(nearest(det, centres) < 0.1)
    assert len(det.accepted) == len(centres)
    why = [r.reason for r in det.rejected if min(np.hypot(*(r.centre - speck_uv).T)) < 1]
    assert len(why) == len(specks) and all("much smaller" in w for w in why)
    # Without the size test the specks pass every other test: they are discs, only smaller.
    off = detect(img, TargetsConfig(polarity="dark", min_relative_diameter=0.0))
    assert np.all(nearest(off, speck_uv) < 0.3)


def test_rendered_far_small_discs_stay():
    rng = np.random.default_rng(4)
    uv, d = _receding_wall()
    uv = uv[:24] * 1.4 + 40.0            # two rows: 12 px down to 3.5 px
    d = d[:24]
    targets = [(homography(c, s, rng.uniform(0, 40), rng.uniform(0, 180)), None)
               for c, s in zip(uv, d)]
    img = render((160, 1040), targets, rng=rng, supersample=4)
    on, off = (detect(img, TargetsConfig(min_relative_diameter=r)) for r in (0.5, 0.0))
    err = np.array([np.hypot(*(on.uv_px - p).T).min() for p in uv])
    # Every disc the detector measures without the size test it measures with it (one of
    # the 3.5 px discs fails the surround test either way, the limit of docs/detection.md).
    assert np.array_equal(on.uv_px, off.uv_px)
    assert (err < 0.15).sum() >= len(uv) - 1 and err[d < 5].min() < 0.15
    assert not any("much smaller" in r.reason for r in on.rejected)
