"""Calibration on board sheets, side by side with the same images and their surveyed reference.

`python -m bench boards` prints this section. Method:

- Rendered sheets: 8 A4 sheets of `fisheye targets --board 8` (44 targets each, 6 coded,
  d = 8 mm) at random poses on the walls and the floor of a 2.4 x 2.8 x 2.4 m room
  (configs/synth_sheets.yaml, rendered into build/synth_sheets when missing, ~8 min), 10
  images of 6000 x 4000 px (6 um, a 24 MP full-frame camera: 8 mm dots and 40 mm markers
  are 3-5 px and 15-20 px at 2 m with 8 um pixels, too small to measure), run twice
  through `fisheye run` with c_mm 20 % off the truth: with the truth's reference.csv, and
  with boards.csv alone. Against the truth: every camera parameter in units of its std, the
  camera's error against its own covariance (chi-square, 10 degrees of freedom: ~10 when the
  std are honest), the ray-grid error (bench/peers/accuracy.py: rays 0-85 deg, after the best
  rotation) and its ratio to the surveyed run's, wrong ids (an observation farther than 1 px
  from the truth projection of its id), uncoded dots identified (of those in the truth of
  >= 2 images), and the scale of the points (similarity fit to the truth).
- Observation-level blocks (tests/board_blocks.py): 8 sheets of 48 targets (every 4th coded)
  at random poses in the paper's 4 x 5 x 3 m room, 10 stations, noise 0.1 px, c 20 % off,
  over 10 seeds: the same figures against the truth.
"""

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import yaml

from bench.bench_unsurveyed import _camera, _nearest_truth, _truth_index
from bench.peers.accuracy import grid_error, truth_lens
from bench.peers.tables import markdown, num
from pipeline import io
from pipeline.boards.block import adjust_on_boards
from pipeline.camera import PARAM_NAMES, Camera, parameter_vector
from pipeline.config import AdjustmentConfig
from pipeline.orient.geometry import similarity_transform
from pipeline.synth.block import write_block
from pipeline.synth.config import load_synth_config
from pipeline.workflow.run import run_config
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block, split_coded

ROOT = Path(__file__).parents[1]
CONFIG = ROOT / "configs" / "synth_sheets.yaml"
BLOCK = ROOT / "build" / "synth_sheets"
SEEDS = 10


def _block():
    if not (BLOCK / "config.yaml").exists():
        write_block(load_synth_config(CONFIG), BLOCK)
    return BLOCK


def _configs(block, folder):
    cfg = yaml.safe_load((block / "config.yaml").read_text(encoding="utf-8"))
    truth = io.read_json(block / "truth" / "camera.json")
    cfg["camera"]["c_mm"] = round(1.2 * truth["parameters"]["c"], 3)
    cfg.setdefault("report", {})["compare"] = False
    paths = {}
    for name, given in (("surveyed", {"reference": str(block / "truth" / "reference.csv")}),
                        ("boards", {"boards": str(block / "boards.csv")})):
        data = {**cfg, "input": {"images": str(block / "images"), **given},
                "output": {"dir": str(folder / name)}}
        paths[name] = folder / f"{name}.yaml"
        paths[name].write_text(yaml.safe_dump(data), encoding="utf-8")
    return paths


def _scale_error(results, reference):
    index = reference.index()
    ids = [p for p in results["points"] if p in index]
    xyz = np.array([[results["points"][p][a]["value"] for a in "XYZ"] for p in ids])
    return abs(similarity_transform(xyz, reference.xyz_m[[index[p] for p in ids]])[0] - 1.0)


def _chi2(results, truth):
    """(camera - truth)^T C^-1 (camera - truth) with C the results' a posteriori covariance
    of the camera parameters: ~ chi-square with as many degrees of freedom as parameters."""
    cov = results["covariance"]
    pick = [cov["labels"].index(n) for n in cov["parameters"]]
    c = np.asarray(cov["matrix"], float)[np.ix_(pick, pick)]
    e = np.array([results["interior"]["common"][n]["value"] - truth[n]
                  for n in cov["parameters"]])
    return float(e @ np.linalg.solve(c, e))


def _ids(out_dir, block):
    """(wrong ids, uncoded dots identified, uncoded dots in >= 2 truth images)."""
    truth, by_image = _truth_index(block)
    obs = io.read_observations(out_dir / "observations.csv")
    nearest = _nearest_truth(obs, truth, by_image)
    ids = np.array(obs.ids, dtype=object)
    wrong = int((nearest != ids).sum())
    dots = {p for p, q in zip(ids, nearest) if p == q and not p.isdigit()}
    counts = dict(zip(*np.unique(np.array(truth.ids), return_counts=True)))
    visible = {p for p, c in counts.items() if not p.isdigit() and c >= 2}
    return wrong, len(dots & visible), len(visible)


def _rendered():
    block = _block()
    truth_json = io.read_json(block / "truth" / "camera.json")
    truth = Camera(truth_json["model"], truth_json["width_px"], truth_json["height_px"],
                   truth_json["pixel_size_mm"], parameter_vector(truth_json["parameters"]))
    reference = io.read_reference(block / "truth" / "reference.csv")
    rows_sum, rows_cam, results, grids = [], [], {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in _configs(block, Path(tmp)).items():
            summary = run_config(path)
            if summary.status != "ok":
                rows_sum.append((name, summary.message, *["-"] * 9))
                continue
            out = Path(summary.out_dir)
            res = io.read_json(out / "results.json")
            results[name] = res
            grids[name] = grid_error(truth_lens(_camera(res, truth)), truth, 85.0)
            wrong, found, visible = _ids(out, block)
            z = [abs(res["interior"]["common"][n]["value"] - truth_json["parameters"][n])
                 / res["interior"]["common"][n]["std"] for n in PARAM_NAMES]
            ratio = grids[name].rms_px / grids["surveyed"].rms_px if "surveyed" in grids \
                else float("nan")
            rows_sum.append((name, len(res["points"]), num(res["sigma0_px"]), num(max(z)),
                             num(_chi2(res, truth_json["parameters"])),
                             num(grids[name].rms_px), num(grids[name].max_px), num(ratio),
                             wrong, f"{found} / {visible} ({100 * found / max(visible, 1):.0f} %)",
                             num(_scale_error(res, reference))))
    if len(results) == 2:
        for n in PARAM_NAMES:
            t = truth_json["parameters"][n]
            cells = []
            for name in ("surveyed", "boards"):
                e = results[name]["interior"]["common"][n]
                cells += [num(e["value"], 6), num(e["std"]), num((e["value"] - t) / e["std"])]
            rows_cam.append((n, num(t, 6), *cells))
    return rows_sum, rows_cam


def _simulated():
    rows = []
    for seed in range(SEEDS):
        bb = board_block(np.random.default_rng(300 + seed), noise_px=0.1)
        coded, unidentified, truth_ids = split_coded(bb.block.observations)
        camera = dataclasses.replace(bb.block.camera, c_mm=1.2 * TRUTH_PARAMS[0])
        try:
            out = adjust_on_boards(coded, bb.layout, camera, AdjustmentConfig(), unidentified)
        except Exception as exc:  # noqa: BLE001 - a failure is a counted outcome here
            rows.append((seed, f"failed: {exc}", *["-"] * 4))
            continue
        data = out.results.to_json()
        z = max(abs(data["interior"]["common"][n]["value"] - TRUTH_PARAMS[k])
                / data["interior"]["common"][n]["std"] for k, n in enumerate(PARAM_NAMES))
        truth_of = {(i, tuple(uv)): p for i, uv, p in zip(unidentified.images,
                                                           unidentified.uv_px, truth_ids)}
        obs = out.observations
        named = [(truth_of.get((i, tuple(uv))), p) for i, p, uv in
                 zip(obs.images, obs.ids, obs.uv_px) if (i, tuple(uv)) in truth_of]
        wrong = sum(t != p for t, p in named)
        scale = _scale_error(data, bb.block.reference)
        rows.append((seed, num(data["sigma0_px"]), num(z), wrong,
                     f"{len(named)} / {len(unidentified)} "
                     f"({100 * len(named) / len(unidentified):.1f} %)", num(scale)))
    return rows


def main():
    rows_sum, rows_cam = _rendered()
    lines = ["## Calibration on board sheets", "",
             "Rendered block of 8 A4 sheets anywhere on the walls and floor (44 targets a "
             "sheet, d = 8 mm), 10 images of 6000 x 4000 px (6 um), run from the images "
             "with c_mm 20 % off, with the surveyed reference and with boards.csv alone:", "",
             markdown(("run", "points", "sigma0 [px]", "max abs(param - truth) / std",
                       "chi2 of the camera error (10 dof)", "ray grid RMS [px]",
                       "ray grid max [px]", "RMS / surveyed RMS",
                       "wrong ids", "uncoded dots identified (of those in >= 2 images)",
                       "scale error"), rows_sum),
             "", "Camera parameters (value, std, (value - truth) / std):", "",
             markdown(("parameter", "truth", "surveyed", "std", "z", "boards", "std", "z"),
                      rows_cam),
             "", f"Observation-level blocks over {SEEDS} seeds (8 sheets of 48 targets, every "
             "4th coded, at random poses in a 4 x 5 x 3 m room, 10 stations, noise 0.1 px, "
             "c 20 % off):", "",
             markdown(("seed", "sigma0 [px]", "max abs(param - truth) / std", "wrong ids",
                       "dots named (of the uncoded discs)", "scale error"), _simulated())]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
