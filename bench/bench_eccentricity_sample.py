"""Eccentricity correction on the committed sample block: is the ray-grid change significant?

`python -m bench eccentricity_sample` prints this section (docs/adjustment.md, "Eccentricity
correction"). The sample block (sample_images/, configs/sample_block.yaml: 3000 x 2000 px,
30 mm discs) is detected as `fisheye run` does and adjusted with the eccentricity off, with
the pipeline's correction, and with the oracle correction (truth camera, orientation and the
scene's normals: bench_eccentricity.true_eccentricity_px). Each calibrated lens is compared
with the truth lens on the ray grid of bench/peers/accuracy.py. Then the same geometry is
simulated: the exact projections of truth/observations.csv plus the true eccentricity plus
Gaussian noise of the detector's own size (what is left of detected - exact after the oracle
correction), over SEEDS noise draws, to show how far one block's ray-grid RMS scatters.
"""

import dataclasses
from pathlib import Path

import numpy as np

from bench.bench_eccentricity import _rms, _table, true_eccentricity_px
from bench.peers.accuracy import grid_error, truth_lens
from pipeline import config, io
from pipeline.adjust.eccentricity import adjust_block
from pipeline.camera import Camera
from pipeline.workflow.measure import detect_to_folder

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "sample_images"
CACHE = ROOT / "build" / "bench_eccentricity_sample"
SEEDS = 40
BAND_DEG = 15


def _truth_camera():
    t = io.read_json(FOLDER / "truth" / "camera.json")
    return Camera.from_parameters(t["model"], t["width_px"], t["height_px"],
                                  t["pixel_size_mm"], t["parameters"])


def _grid_px(result, truth):
    camera = Camera(truth.model, truth.width_px, truth.height_px, truth.pixel_size_mm,
                    result.state.params[0])
    return grid_error(truth_lens(camera), truth, 85.0).rms_px


def _adjust(obs, uv, ref, cfg, mode):
    """(AdjustmentResult, EccentricityCorrection or None) of obs with centres uv."""
    moved = io.Observations(obs.images, obs.ids, uv, obs.sigma_px, obs.extra)
    targets = dataclasses.replace(cfg.targets, eccentricity=mode)
    result, correction, _ = adjust_block(moved, ref, cfg.camera, cfg.adjustment, targets)
    return result, correction


def detected(cfg, ref, truth):
    """Rows of the table of the rendered block, and the detector's per-axis noise."""
    if not (CACHE / "observations.csv").is_file():
        detect_to_folder(cfg, CACHE, progress=False)
    obs = io.read_observations(CACHE / "observations.csv")
    exact = io.read_observations(FOLDER / "truth" / "observations.csv")
    key = {pair: k for k, pair in enumerate(zip(exact.images, exact.ids))}
    error = obs.uv_px - exact.uv_px[[key[pair] for pair in zip(obs.images, obs.ids)]]
    oracle = true_eccentricity_px(FOLDER, obs, cfg.targets.dot_diameter_m)
    auto, corr = _adjust(obs, obs.uv_px, ref, cfg, "auto")
    rows = []
    for label, result, applied in (
            ("off", _adjust(obs, obs.uv_px, ref, cfg, "off")[0], np.zeros_like(oracle)),
            ("auto (the pipeline's correction)", auto, corr.offsets_px),
            ("oracle correction (truth geometry)",
             _adjust(obs, obs.uv_px - oracle, ref, cfg, "off")[0], oracle)):
        rows.append([label, f"{_grid_px(result, truth):.5f}", f"{result.sigma0_px:.5f}",
                     f"{_rms(error - applied):.5f}", f"{_rms(applied - oracle):.6f}"])
    incidence = np.array(exact.extra["incidence_deg"], float)[
        [key[pair] for pair in zip(obs.images, obs.ids)]]
    bands = radial_bands(obs.uv_px - error, incidence, truth, error, oracle)
    return rows, bands, _rms(error - oracle) / np.sqrt(2.0)


def radial_bands(uv_exact, incidence, truth, error, oracle):
    """Rows: per incidence band, the mean radial component (outward from the principal point)
    of detected - exact, of the true eccentricity and of what the detector adds to it."""
    centre = truth.mm_to_px(truth.params[[1, 2]])
    out = uv_exact - centre
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
    rows = []
    for lo in range(0, 90, BAND_DEG):
        m = (incidence >= lo) & (incidence < lo + BAND_DEG)
        if m.any():
            radial = [np.einsum("ij,ij->i", v[m], out[m]).mean()
                      for v in (error, oracle, error - oracle)]
            rows.append([f"{lo}-{lo + BAND_DEG}", int(m.sum()), *(f"{r:+.4f}" for r in radial),
                         f"{_rms(error[m] - oracle[m]) / np.sqrt(2 * m.sum()):.4f}"])
    return rows


def simulated(cfg, ref, truth, sigma_px):
    """ray-grid RMS (seeds, 2) off / auto of the exact projections + eccentricity + noise."""
    exact = io.read_observations(FOLDER / "truth" / "observations.csv")
    ecc = true_eccentricity_px(FOLDER, exact, cfg.targets.dot_diameter_m)
    noise_free = [_grid_px(_adjust(exact, exact.uv_px + ecc, ref, cfg, m)[0], truth)
                  for m in ("off", "auto")]
    grids = []
    for seed in range(SEEDS):
        uv = exact.uv_px + ecc + sigma_px * np.random.default_rng(seed).standard_normal(
            exact.uv_px.shape)
        grids.append([_grid_px(_adjust(exact, uv, ref, cfg, m)[0], truth)
                      for m in ("off", "auto")])
    return noise_free, np.array(grids)


def main():
    cfg = dataclasses.replace(config.load(ROOT / "configs" / "sample_block.yaml"), jobs=1)
    ref = io.read_reference(FOLDER / "reference.csv")
    truth = _truth_camera()
    rows, bands, sigma = detected(cfg, ref, truth)
    noise_free, grids = simulated(cfg, ref, truth, sigma)
    stats = [[m, f"{noise_free[k]:.5f}", f"{grids[:, k].mean():.5f}",
              f"{np.median(grids[:, k]):.5f}",
              "{:.5f} / {:.5f}".format(*np.percentile(grids[:, k], [10, 90]))]
             for k, m in enumerate(("off", "auto"))]
    better = int((grids[:, 1] < grids[:, 0]).sum())
    return "\n".join([
        "## Eccentricity correction on the sample block (ray grid)", "",
        "The committed renders (configs/sample_block.yaml, 30 mm discs, 3000 x 2000 px), "
        "detected, adjusted with targets.eccentricity off, auto, and with the oracle correction "
        "(truth camera, orientation and normals). Ray grid: the calibrated lens against the "
        "truth lens, rays 0-85 deg after the best rotation (bench/peers/accuracy.py). Detected "
        "- exact: the corrected centres against truth/observations.csv. Correction - oracle: "
        "the applied correction against the oracle one.", "",
        _table(["adjusted", "ray grid RMS px", "sigma0 px", "detected - exact RMS px",
                "correction - oracle RMS px"], rows), "",
        "Mean radial component (px, + outward) of detected - exact, by incidence: the true "
        "eccentricity and the rest, the detector's own bias (standard error of a mean in the "
        "last column):", "",
        _table(["incidence deg", "obs", "detected - exact", "true eccentricity",
                "detector's rest", "std error"], bands), "",
        f"The same geometry simulated: exact projections + true eccentricity + Gaussian noise "
        f"of {sigma:.4f} px per axis (the detector's, after the oracle correction), {SEEDS} "
        "draws; ray-grid RMS of the calibrated lens:", "",
        _table(["eccentricity", "noise-free", "mean", "median", "10 % / 90 %"], stats), "",
        f"auto beats off in {better} of {SEEDS} draws. One block's ray-grid RMS scatters over "
        "the whole 10-90 % range by noise alone, so a difference of that size between off and "
        "auto on one block says nothing about the correction; the noise-free row and the "
        "correction - oracle column do. The radial table shows where this block's draw comes "
        "from: the detector adds a small outward bias at mid incidence which the uncorrected "
        "(inward) eccentricity happens to cancel there.", ""])
