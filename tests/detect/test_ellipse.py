"""Disc centre on rendered discs of known centre over tilt, size, noise and polarity."""

import numpy as np
import pytest

from pipeline.detect.ellipse import fit_disc
from pipeline.detect.imageio import from_array
from tests.detect.disc_render import homography, render


def disc_case(rng, diameter_px, tilt_deg, polarity="bright", noise=0.005, perspective=0.0,
              srgb=True, **kw):
    size = int(diameter_px * 3.2) + 14
    centre = size / 2 + rng.uniform(-0.5, 0.5, 2)
    h = homography(centre, diameter_px, tilt_deg, rng.uniform(0, 180), rng.uniform(0, 360),
                   perspective)
    img = render((size, size), [(h, None)], rng=rng, noise=noise, polarity=polarity,
                 supersample=10 if diameter_px < 12 else 6, srgb=srgb, **kw)
    # The true image of the disc centre is H(0, 0); the start ellipse is the true one, 15 %
    # too large and half a pixel off, as a candidate's moments would give it.
    shape = np.linalg.inv(h[:2, :2] @ h[:2, :2].T / 4.0) / 1.15**2
    return from_array(img), centre, shape, centre + rng.uniform(-0.5, 0.5, 2)


def fit_errors(rng, n, polarity="bright", **case):
    errs, stds = [], []
    for _ in range(n):
        img, truth, shape, start = disc_case(rng, polarity=polarity, **case)
        fit = fit_disc(img.data, start, shape)
        assert fit.ok, fit.reason
        errs.append(fit.centre - truth)
        stds.append(fit.std)
    return np.array(errs), np.array(stds)


@pytest.mark.parametrize("diameter_px, tilt_deg, tol_rms", [
    (5, 0, 0.03), (5, 50, 0.04), (8, 60, 0.03), (14, 0, 0.015), (14, 70, 0.03),
    (30, 45, 0.012), (60, 75, 0.015)])
@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_centre_over_size_and_tilt(diameter_px, tilt_deg, tol_rms, polarity):
    rng = np.random.default_rng(diameter_px * 100 + tilt_deg)
    errs, stds = fit_errors(rng, 4, polarity, diameter_px=diameter_px, tilt_deg=tilt_deg)
    rms = np.sqrt((errs**2).sum(1).mean())
    assert rms < tol_rms
    assert np.abs(errs).max() < 3 * tol_rms


def test_std_follows_noise():
    rng = np.random.default_rng(7)
    low = fit_errors(rng, 6, diameter_px=8, tilt_deg=30, noise=0.004)
    high = fit_errors(rng, 6, diameter_px=8, tilt_deg=30, noise=0.08)
    # (Both also hold the model floor STD_FLOOR_PX, added in quadrature.)
    assert high[1].mean() > 2 * low[1].mean()
    # The std is an honest weight: errors are of its size, not many times larger.
    for errs, stds in (low, high):
        assert np.mean((errs / stds) ** 2) < 6.0
    assert np.sqrt((high[0] ** 2).sum(1).mean()) < 0.15


def conic_centre(h):
    """Centre of the image of the disc's rim (a conic) under homography h."""
    hinv = np.linalg.inv(h)
    c = hinv.T @ np.diag([1.0, 1.0, -0.25]) @ hinv
    return -np.linalg.solve(c[:2, :2], c[:2, 2])


def test_uneven_light_does_not_bias():
    rng = np.random.default_rng(8)
    errs, _ = fit_errors(rng, 4, diameter_px=24, tilt_deg=40, light_gradient=(0.8, -0.6))
    assert np.sqrt((errs**2).sum(1).mean()) < 0.02


def test_perspective_gives_the_ellipse_centre_not_the_projected_centre():
    """Under perspective the fit finds the centre of the imaged ellipse; the projected disc
    centre differs by the eccentricity, which is geometry, not a detector error."""
    rng = np.random.default_rng(11)
    size = 110
    h = homography((55.3, 54.8), 30, 50, 30, 10, perspective=0.05)
    img = from_array(render((size, size), [(h, None)], rng=rng))
    shape = np.linalg.inv(h[:2, :2] @ h[:2, :2].T / 4.0)
    fit = fit_disc(img.data, (55, 55), shape)
    eccentricity = np.hypot(*(conic_centre(h) - (55.3, 54.8)))
    assert eccentricity > 0.1
    assert np.hypot(*(fit.centre - conic_centre(h))) < 0.02


def test_masked_bayer_samples():
    """Fitting only the green sites of a mosaic (half the pixels) keeps the centre."""
    rng = np.random.default_rng(9)
    img, truth, shape, start = disc_case(rng, 12, 30, srgb=False)
    valid = np.zeros(img.shape, bool)
    valid[0::2, 1::2] = valid[1::2, 0::2] = True
    data = img.data.copy()
    data[~valid] = 0.0  # the red and blue sites carry nothing usable
    fit = fit_disc(data, start, shape, valid=valid)
    assert fit.ok and np.hypot(*(fit.centre - truth)) < 0.03


def test_window_at_the_border_is_refused():
    rng = np.random.default_rng(10)
    img, truth, shape, start = disc_case(rng, 12, 0)
    fit = fit_disc(img.data[:, : int(truth[0]) + 3], start, shape)
    assert not fit.ok and "border" in fit.reason


def test_a_poor_start_is_fitted_again_in_its_own_window(monkeypatch):
    """A start from a marker's prediction or a guide: 35 % too large and a pixel off. The
    window cut for it holds the black square's edge of a 4 px disc; the fit is done again
    in the window of its first result and ends as good as from a candidate's start."""
    from pipeline.detect import ellipse

    def errors(rng, refit=True):
        if not refit:
            monkeypatch.setattr(ellipse, "_window_moved", lambda *a: False)
        out = []
        for _ in range(30):
            img, truth, shape, _ = disc_case(rng, 4.0, 45.0)
            start = truth + rng.uniform(-1.0, 1.0, 2)
            fit = fit_disc(img.data, start, shape / 1.35**2 * 1.15**2)
            out.append(np.hypot(*(fit.centre - truth)) if fit.ok else np.inf)
        monkeypatch.undo()
        return np.array(out)

    good = errors(np.random.default_rng(21))
    assert np.all(good < 0.1) and np.sqrt(np.mean(good**2)) < 0.04
    # Without the second fit the same starts leave errors about twice as large.
    once = errors(np.random.default_rng(21), refit=False)
    assert np.sqrt(np.mean(once[np.isfinite(once)] ** 2)) > 1.5 * np.sqrt(np.mean(good**2))
