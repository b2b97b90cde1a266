"""`fisheye detect` on a small synthetic block (pipeline.synth) against its truth: ids, centres,
guided measurement, a bad image in the batch, parallel processes."""

import csv
import shutil

import numpy as np
import pytest
import yaml

from pipeline import io
from pipeline.cli import main as cli_main
from pipeline.synth.block import render_image, write_truth
from pipeline.synth.config import synth_config
from pipeline.synth.scene import build_scene
from pipeline.synth.sensor import image_path, write_image

# A third of the paper's resolution with discs of 35 mm: target images of 3-12 px like the
# full-size block's, in a ninth of the pixels.
BLOCK = {"camera": {"width_px": 1500, "height_px": 1000, "pixel_size_mm": 0.024},
         "targets": {"dot_diameter_m": 0.035},
         "layout": {"n_targets": 80, "ring_step_deg": 8.0, "max_incidence_deg": 84.0},
         "stations": {"convergent": False}, "jobs": 1}


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    out = tmp_path_factory.mktemp("block")
    cfg = synth_config(BLOCK)
    scene = build_scene(cfg)
    write_truth(scene, out)
    write_image(image_path(out / "images", "img_00", cfg.render), render_image(scene, 0, jobs=1),
                cfg.render)
    return out


def run(config_path, out, **overrides):
    data = yaml.safe_load(config_path.read_text())
    for key, value in overrides.items():
        section, _, name = key.partition(".")
        if name:
            data.setdefault(section, {})[name] = value
        else:
            data[section] = value
    cfg_path = out / "run.yaml"
    out.mkdir(parents=True, exist_ok=True)
    cfg_path.write_text(yaml.safe_dump(data))
    return cli_main(["detect", str(cfg_path), "--out", str(out / "det")])


def compare(obs, truth):
    index = {(i, p): k for k, (i, p) in enumerate(zip(truth.images, truth.ids))}
    rows = [index.get((i, p), -1) for i, p in zip(obs.images, obs.ids)]
    assert -1 not in rows, "an id that the truth does not have at that image"
    err = np.hypot(*(obs.uv_px - truth.uv_px[rows]).T)
    return err, rows


def test_block_ids_and_centres(block, tmp_path):
    assert run(block / "config.yaml", tmp_path,
               **{"input.images": str(block / "images"),
                  "input.reference": str(block / "reference.csv")}) == 0
    obs = io.read_observations(tmp_path / "det" / "observations.csv")
    truth = io.read_observations(block / "truth" / "observations.csv")
    err, rows = compare(obs, truth)
    assert err.max() < 0.15                     # no wrong id, no outlier
    assert np.sqrt(np.mean(err**2)) < 0.035
    # The design range starts at ~4 px; the block also has smaller, unmeasurable discs.
    big = np.array(truth.extra["diameter_px"], float) >= 4.0
    assert big.sum() > 40
    found = np.isin(np.arange(len(truth)), rows)
    assert found[big].mean() >= 0.98
    assert np.all(obs.sigma_px >= 0.005) and np.all(obs.sigma_px < 0.2)
    assert set(obs.extra["kind"]) == {"coded", "uncoded"}
    assert (tmp_path / "det" / "overlays" / "img_00.jpg").stat().st_size > 10000
    with open(tmp_path / "det" / "detections.csv") as handle:
        summary = list(csv.DictReader(handle))
    assert summary[0]["status"] == "ok" and int(summary[0]["found"]) >= len(obs)


def test_bad_image_is_reported_and_the_batch_goes_on(block, tmp_path):
    images = tmp_path / "images"
    images.mkdir()
    shutil.copy(block / "images" / "img_00.png", images / "img_00.png")
    shutil.copy(block / "images" / "img_00.png", images / "img_10.png")
    (images / "img_2.png").write_bytes(b"broken")
    assert run(block / "config.yaml", tmp_path, jobs=2,
               **{"input.images": str(images),
                  "input.reference": str(block / "reference.csv")}) == 0
    with open(tmp_path / "det" / "detections.csv") as handle:
        summary = {r["image"]: r for r in csv.DictReader(handle)}
    assert list(summary) == ["img_00", "img_2", "img_10"]   # natural order
    assert summary["img_2"]["status"] == "failed"
    assert "cannot decode" in summary["img_2"]["message"]
    obs = io.read_observations(tmp_path / "det" / "observations.csv")
    a = obs.subset([i == "img_00" for i in obs.images])
    b = obs.subset([i == "img_10" for i in obs.images])
    assert a.ids == b.ids and np.allclose(a.uv_px, b.uv_px)


def test_guided_measurement(block, tmp_path):
    truth = io.read_observations(block / "truth" / "observations.csv")
    rng = np.random.default_rng(3)
    big = np.flatnonzero(np.array(truth.extra["minor_px"], float) >= 3.0)[:20]
    approx = truth.subset(np.isin(np.arange(len(truth)), big))
    uv = approx.uv_px + rng.uniform(-2.0, 2.0, approx.uv_px.shape)
    ids = (*approx.ids, "nowhere")
    uv = np.vstack([uv, [40.0, 40.0]])
    io.write_observations(tmp_path / "approx.csv", io.Observations(
        ("img_00",) * len(ids), ids, uv, np.full((len(ids), 2), np.nan), {}))
    assert run(block / "config.yaml", tmp_path,
               **{"input.images": str(block / "images"), "input.reference": "",
                  "input.approximate": str(tmp_path / "approx.csv")}) == 0
    obs = io.read_observations(tmp_path / "det" / "observations.csv")
    assert set(obs.ids) == set(approx.ids)
    err, _ = compare(obs, truth)
    assert err.max() < 0.1
    with open(tmp_path / "det" / "detections.csv") as handle:
        assert "nowhere not found" in next(csv.DictReader(handle))["message"]


def test_without_reference_coded_targets_by_marker_and_discs_kept(block, tmp_path):
    assert run(block / "config.yaml", tmp_path,
               **{"input.images": str(block / "images"), "input.reference": ""}) == 0
    obs = io.read_observations(tmp_path / "det" / "observations.csv")
    truth = io.read_observations(block / "truth" / "observations.csv")
    err, rows = compare(obs, truth)              # marker ids are the target ids
    assert err.max() < 0.15 and set(obs.extra["kind"]) == {"coded"}
    assert run(block / "config.yaml", tmp_path / "ref",
               **{"input.images": str(block / "images"),
                  "input.reference": str(block / "reference.csv")}) == 0
    surveyed = io.read_observations(tmp_path / "ref" / "det" / "observations.csv")
    coded = {p for p, k in zip(surveyed.ids, surveyed.extra["kind"]) if k == "coded"}
    assert set(obs.ids) == coded                 # the same coded targets as with a reference
    discs = io.read_observations(tmp_path / "det" / "unidentified.csv")
    assert all(p.startswith("?") for p in discs.ids)
    uncoded = truth.subset([int(p) >= 1000 for p in truth.ids])
    d = np.linalg.norm(discs.uv_px[:, None] - uncoded.uv_px[None], axis=-1).min(0)
    big = np.array(uncoded.extra["diameter_px"], float) >= 4.0
    assert (d[big] < 0.15).mean() >= 0.95        # the uncoded discs are there to be matched
