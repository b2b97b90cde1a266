"""detect() on small rendered scenes: coded and uncoded targets, both polarities, and the
degradations of real photographs (JPEG q50, sharpening, uneven light, glare, occlusion)."""

import cv2
import numpy as np
import pytest

from pipeline.config import TargetsConfig
from pipeline.detect.detector import detect
from tests.detect.disc_render import homography, render

# The layouts put 5 and 18 px discs side by side, which no target field of one disc size
# does: the size test against the neighbours (population.py, tested there) is off here.
MIXED = {"min_relative_diameter": 0.0}
CFG = TargetsConfig(**MIXED)


def layout(rng, coded=True, rows=2, cols=5):
    targets = []
    for r in range(rows):
        for c in range(cols):
            d = (5, 7, 10, 14, 18)[c % 5]
            centre = np.array([55 + 120 * c, 45 + 230 * r]) + rng.uniform(-2, 2, 2)
            h = homography(centre, d, rng.uniform(0, 55), rng.uniform(0, 180),
                           rng.uniform(-15, 15))
            targets.append((h, 10 * r + c if coded and (r + c) % 2 == 0 else None))
    return targets


def truth(targets):
    return np.array([t[0][:2, 2] for t in targets]), [t[1] for t in targets]


def nearest(det, uv):
    if not det.accepted:
        return np.full(len(uv), np.inf), np.zeros(len(uv), int)
    d = np.hypot(*(det.uv_px[None] - uv[:, None]).transpose(2, 0, 1))
    return d.min(1), d.argmin(1)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(5)
    targets = layout(rng)
    return render((470, 600), targets, rng=rng, supersample=6), targets


def test_finds_every_target_with_its_id(scene):
    img, targets = scene
    det = detect(img, CFG)
    uv, ids = truth(targets)
    err, k = nearest(det, uv)
    assert np.all(err < 0.08), err
    assert np.sqrt(np.mean(err[2:] ** 2)) < 0.025   # beyond the 5 px discs
    got = [det.accepted[i].marker_id for i in k]
    assert got == ids
    assert len(det.accepted) == len(targets)          # nothing else passed as a target
    assert det.summary()["coded"] == sum(i is not None for i in ids)


def degrade(img8, rng):
    """Uneven light, glare on a black square, sharpening halo and JPEG quality 50."""
    lin = (img8 / 255.0) ** 2.2
    h, w = lin.shape
    ys, xs = np.mgrid[0:h, 0:w]
    lin = lin * (0.6 + 0.8 * xs / w)
    lin += 0.25 * np.exp(-((xs - 300) ** 2 + (ys - 260) ** 2) / (2 * 6.0**2))
    enc = np.clip(lin, 0, 1) ** (1 / 2.2) * 255
    blur = cv2.GaussianBlur(enc, (0, 0), 1.2)
    sharp = np.clip(enc + 0.8 * (enc - blur), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", sharp, [cv2.IMWRITE_JPEG_QUALITY, 50])
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


def test_degraded_photograph(scene):
    img, targets = scene
    rng = np.random.default_rng(6)
    bad = degrade(img, rng)
    # Hide half of one disc behind a grey strip: it must not pass with a biased centre.
    uv, ids = truth(targets)
    hidden = 8
    u, v = np.round(uv[hidden]).astype(int)
    bad[v - 15:v + 15, u:u + 15] = 120
    det = detect(bad, CFG)
    err, k = nearest(det, uv)
    visible = np.arange(len(uv)) != hidden
    found = err[visible] < 0.15
    assert found.mean() >= 0.85
    assert np.sqrt(np.mean(err[visible][found][1:] ** 2)) < 0.06
    assert err[hidden] > 1.0 or err[hidden] < 0.15
    for d in det.accepted:   # no fragment anywhere else
        assert np.hypot(*(uv - d.uv_px).T).min() < 0.15
    assert any(r.reason for r in det.rejected)


def test_dark_dots_on_white_paper():
    rng = np.random.default_rng(7)
    targets = layout(rng, coded=False, rows=1)
    img = render((150, 600), targets, rng=rng, polarity="dark", supersample=6)
    det = detect(img, TargetsConfig(polarity="dark", **MIXED))
    uv, _ = truth(targets)
    err, _ = nearest(det, uv)
    assert np.all(err < 0.08)
    assert len(det.accepted) == len(targets)
    # The same image read with the wrong polarity finds no dots.
    assert not any(np.hypot(*(uv - d.uv_px).T).min() < 0.5
                   for d in detect(img, TargetsConfig()).accepted)


def test_raw_mosaic_measured_on_green_photosites(tmp_path):
    """A DNG whose red and blue sites hold a different, shifted scene: only the green sites
    may enter the centre, so the centres are those of the green scene."""
    from pipeline.detect.imageio import read_green
    from tests.detect.disc_render import write_dng

    rng = np.random.default_rng(12)
    targets = layout(rng, coded=False, rows=1)
    green = render((150, 600), targets, rng=rng, srgb=False, supersample=6)
    shifted = np.roll(green, (1, 2), axis=(0, 1))  # what red/blue would wrongly contribute
    mosaic = shifted.copy()
    sites = np.zeros(green.shape, bool)
    sites[0::2, 1::2] = sites[1::2, 0::2] = True
    mosaic[sites] = green[sites]
    write_dng(tmp_path / "scene.dng", np.round(64 + mosaic * 4031).astype(np.uint16))
    det = detect(read_green(tmp_path / "scene.dng"), CFG)
    uv, _ = truth(targets)
    err, _ = nearest(det, uv)
    assert np.all(err < 0.1), err
    assert np.sqrt(np.mean(err[1:] ** 2)) < 0.04


def test_large_discs_and_a_dense_marker_surround():
    rng = np.random.default_rng(13)
    targets = [(homography((110, 110), 60, 20, 10, 5), None),
               (homography((330, 90), 40, 50, 100, -10), 7)]
    img = render((420, 460), targets, rng=rng, supersample=4)
    det = detect(img, CFG)
    uv, ids = truth(targets)
    err, k = nearest(det, uv)
    assert np.all(err < 0.03), err
    assert [det.accepted[i].marker_id for i in k] == ids
    assert len(det.accepted) == 2


def test_marker_disc_assignment_reasons():
    from pipeline.detect.coded import Marker, assign_discs, marker_corners_local

    def marker(marker_id, centre_px, px_per_d=10.0):
        local = marker_corners_local(5.0, 4.5)
        h = np.array([[px_per_d, 0, centre_px[0]], [0, -px_per_d, centre_px[1]], [0, 0, 1.0]])
        corners = local * [px_per_d, -px_per_d] + centre_px
        return Marker(marker_id, corners, h, px_per_d)

    discs = np.array([[100.0, 100.0], [300.0, 100.0]])
    markers = [marker(1, (100.5, 100.0)), marker(2, (99.0, 101.0)), marker(3, (300, 102)),
               marker(4, (500, 100))]
    pick, reasons = assign_discs(markers, discs, np.array([10.0, 10.0]))
    assert list(pick) == [-1, -1, 1, -1]
    assert reasons == ["disc claimed by two markers", "disc claimed by two markers", "",
                       "marker without a disc"]
    # A disc of the wrong size for its marker (a module, a stray blob) is not its disc.
    pick, reasons = assign_discs(markers[2:3], discs, np.array([10.0, 30.0]))
    assert list(pick) == [-1] and reasons == ["marker without a disc"]
