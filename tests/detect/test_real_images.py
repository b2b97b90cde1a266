"""Six real photographs of a PhotoModeler calibration sheet (tests/data/camcal_dev, README
there): black dots 18-50 px on white paper beside a wooden floor, light falling off, glare,
JPEG quality about 50, the four corner dots inside ring marks."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline import config, io
from pipeline.adjust.engine import adjust
from pipeline.detect.detector import detect
from pipeline.detect.imageio import read_green
from pipeline.workflow.measure import detect_to_folder

DATA = Path(__file__).resolve().parents[1] / "data" / "camcal_dev"


@pytest.fixture(scope="module")
def cfg():
    return config.load(DATA / "config.yaml")


@pytest.fixture(scope="module")
def approximate():
    return io.read_observations(DATA / "approximate.csv")


@pytest.fixture(scope="module")
def guided(cfg, tmp_path_factory):
    folder = tmp_path_factory.mktemp("camcal_guided")
    detect_to_folder(cfg, folder, progress=False)
    return folder


def test_guided_measures_every_listed_mark(guided, approximate):
    obs = io.read_observations(guided / "observations.csv")
    assert len(obs) >= 590
    listed = {(i, p): uv for i, p, uv in zip(approximate.images, approximate.ids,
                                                approximate.uv_px)}
    moved = np.array([np.hypot(*(uv - listed[(i, p)])) for i, p, uv in
                      zip(obs.images, obs.ids, obs.uv_px)])
    # Measured within the guide gate, and never the guide position itself (the guides are
    # PhotoModeler's marks moved by up to 2.5 px).
    assert moved.max() < 5.0
    assert moved.min() > 1e-3 and np.median(moved) > 0.5
    summary = (guided / "detections.csv").read_text()
    for line in summary.splitlines()[1:]:
        if line.split(",")[-1]:          # every mark not measured is named with its reason
            assert "not found" in line or "gate" in line or "measured as" in line


def test_guided_bundle_sigma0(guided, cfg):
    obs = io.read_observations(guided / "observations.csv")
    ref = io.read_reference(DATA / "reference.csv")
    settings = dataclasses.replace(cfg.adjustment, outlier_rejection=False)
    result = adjust(obs, ref, cfg.camera, settings)
    # Every measured mark kept. PhotoModeler's own marks give 0.1479 px in this bundle; an
    # echo of the guides about 1.3 px.
    assert result.converged
    assert result.sigma0_px <= 0.140


def _detect_all(targets, approximate):
    """[(Detections, listed marks (n, 2))] of every image, unguided."""
    out = []
    for name in approximate.image_names():
        det = detect(read_green(DATA / "images" / f"{name}.JPG"), targets)
        out.append((det, approximate.uv_px[np.array([i == name for i in approximate.images])]))
    return out


@pytest.fixture(scope="module")
def unguided(cfg, approximate):
    return _detect_all(cfg.targets, approximate)


def _far(uv, marks):
    """Mask of the points uv (n, 2) more than 3 px from every listed mark."""
    if not len(uv):
        return np.zeros(0, bool)
    return np.hypot(*(uv[None] - marks[:, None]).transpose(2, 0, 1)).min(0) >= 3


@pytest.mark.parametrize("change", [{"min_diameter_px": 10.0}, {}])
def test_unguided_finds_the_dots_and_few_else(cfg, approximate, unguided, change):
    """Without guides: the dots found as discs, within 3 px of PhotoModeler's marks moved by
    up to 2.5 px; specks and wood grain under 10 px are not targets here (the README's
    dots are 18-50 px): min_diameter_px can say so, and at the defaults the size test
    against the neighbouring discs (min_relative_diameter) tells them apart."""
    detections = (_detect_all(dataclasses.replace(cfg.targets, **change), approximate)
                  if change else unguided)
    found = false = listed = 0
    for det, uv in detections:
        found += int((~_far(uv, det.uv_px)).sum())
        false += int(_far(det.uv_px, uv).sum())
        listed += len(uv)
    assert found >= 0.98 * listed
    assert false <= 0.01 * listed


def test_the_size_test_takes_out_specks_not_dots(unguided, approximate):
    """What the size test rejects at the defaults would otherwise pass every test of a disc
    (it runs last): more than 1 % false discs, and never a listed dot."""
    specks = dots = 0
    for det, uv in unguided:
        small = np.array([r.centre for r in det.rejected if "much smaller" in r.reason])
        far = _far(small.reshape(-1, 2), uv)
        specks += int(far.sum())
        dots += int((~far).sum())
    assert specks > 0.01 * len(approximate) and dots == 0
