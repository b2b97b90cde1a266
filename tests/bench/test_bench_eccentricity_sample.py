"""The sample block's geometry without noise: the correction recovers the truth lens."""

import dataclasses

import numpy as np

from bench.bench_eccentricity import true_eccentricity_px
from bench.bench_eccentricity_sample import (
    FOLDER,
    ROOT,
    _adjust,
    _grid_px,
    _truth_camera,
    radial_bands,
)
from pipeline import config, io


def test_exact_centroids_of_the_sample_block_give_the_truth_lens_only_when_corrected():
    cfg = dataclasses.replace(config.load(ROOT / "configs" / "sample_block.yaml"), jobs=1)
    ref = io.read_reference(FOLDER / "reference.csv")
    exact = io.read_observations(FOLDER / "truth" / "observations.csv")
    truth = _truth_camera()
    ecc = true_eccentricity_px(FOLDER, exact, cfg.targets.dot_diameter_m)
    grid = {m: _grid_px(_adjust(exact, exact.uv_px + ecc, ref, cfg, m)[0], truth)
            for m in ("off", "auto")}
    assert grid["auto"] < 1e-4 < 1e-3 < grid["off"]


def test_radial_bands_split_a_radial_offset_from_the_eccentricity():
    truth = _truth_camera()
    centre = truth.mm_to_px(truth.params[[1, 2]])
    uv = centre + np.array([[100.0, 0.0], [0.0, -200.0], [-300.0, 0.0]])
    outward = (uv - centre) / np.linalg.norm(uv - centre, axis=1, keepdims=True)
    ecc = 0.01 * outward
    rows = radial_bands(uv, np.array([5.0, 20.0, 25.0]), truth, ecc + 0.002 * outward, ecc)
    assert [r[:5] for r in rows] == [["0-15", 1, "+0.0120", "+0.0100", "+0.0020"],
                                     ["15-30", 2, "+0.0120", "+0.0100", "+0.0020"]]
