"""Board flex (adjustment.board_flex: paraboloid) against boards bent by a known paraboloid.

`python -m bench flex` prints this section. Method:

- Observation-level sheet blocks (tests/board_blocks.py): 8 sheets of 48 targets
  (245 x 175 mm) at random poses in the paper's 4 x 5 x 3 m room, 10 stations, noise
  0.1 px, c 20 % off, every sheet bent by k1, k2 uniform in +-2 mm, over 5 seeds, adjusted
  on the boards with flex and without: sigma0, observations data snooping removed, the
  largest |camera parameter - truth| / std, the largest |k - truth| / std of the 16 flex
  terms and the RMS of k's std.
- A rendered ChArUco board (the 12 x 9 board of 60 mm squares, k1 = 3 mm, k2 = -2 mm,
  12 views with the paper's equisolid lens on a 1125 x 750 px, 32 um sensor; the setting of
  tests/charuco_block.py) through `fisheye run` with flex and without: k1, k2 against the
  truth, sigma0, the largest |camera parameter - truth| / std and the ray-grid error
  (bench/peers/accuracy.py: rays 0-85 deg, after the best rotation).
"""

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import yaml

from bench.peers.accuracy import grid_error, truth_lens
from bench.peers.tables import markdown, num
from pipeline import results as results_file
from pipeline.adjust import flex
from pipeline.boards.block import adjust_on_boards
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig
from pipeline.synth.charuco import write_charuco_block
from pipeline.synth.config import synth_config
from pipeline.workflow.run import run_config
from tests.blocks import TRUTH_PARAMS
from tests.board_blocks import board_block
from tests.charuco_block import SETTINGS, truth_camera

SEEDS = 5
SHEET_FLEX_M = 2e-3
CHARUCO_FLEX_M = (0.003, -0.002)


def _worst_camera(data, truth):
    return max(abs(data["interior"]["common"][n]["value"] - t)
               / data["interior"]["common"][n]["std"] for n, t in zip(PARAM_NAMES, truth))


def _sheets():
    rows = []
    for seed in range(SEEDS):
        bend = np.random.default_rng([seed, 11]).uniform(-SHEET_FLEX_M, SHEET_FLEX_M, (8, 2))
        bb = board_block(np.random.default_rng(seed), noise_px=0.1, flex_m=bend)
        camera = dataclasses.replace(bb.block.camera, c_mm=bb.block.camera.c_mm * 1.2)
        for mode in ("paraboloid", "off"):
            out = adjust_on_boards(bb.block.observations, bb.layout, camera,
                                   AdjustmentConfig(board_flex=mode))
            data = out.results.to_json()
            worst, std = "-", "-"
            if mode == "paraboloid":
                est = flex.estimates(out.result.layout, out.result.state, out.result.cov)
                z = [abs(est[b][t]["value"] - bend[k, i]) / est[b][t]["std"]
                     for k, b in enumerate(bb.layout.names) for i, t in enumerate(flex.TERMS)]
                s = [est[b][t]["std"] for b in est for t in flex.TERMS]
                worst, std = num(max(z)), num(1e3 * float(np.sqrt(np.mean(np.square(s)))))
            rows.append((seed, mode, num(data["sigma0_px"]), len(data["outliers"]),
                         num(_worst_camera(data, TRUTH_PARAMS)), worst, std))
    return rows


def _charuco():
    settings = {**SETTINGS, "charuco": {**SETTINGS["charuco"], "views": 12,
                                        "flex_k1_m": CHARUCO_FLEX_M[0],
                                        "flex_k2_m": CHARUCO_FLEX_M[1]}}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_charuco_block(synth_config(settings), folder)
        truth = truth_camera(folder)
        truth_params = [truth.parameter_dict()[n] for n in PARAM_NAMES]
        for mode in ("paraboloid", "off"):
            data = yaml.safe_load((folder / "config.yaml").read_text())
            data["adjustment"]["board_flex"] = mode
            path = folder / f"config_{mode}.yaml"
            path.write_text(yaml.safe_dump(data))
            summary = run_config(path, out=folder / mode)
            if summary.status != "ok":
                rows.append((mode, summary.status, "-", "-", "-", "-", "-"))
                continue
            res = results_file.read(folder / mode / "results.json")
            grid = grid_error(truth_lens(res.camera_model()), truth, 85.0)
            bend = (res.survey or {}).get("boards", {}).get("boards", {}) \
                .get("charuco", {}).get("flex_m")
            ks = ["-", "-"] if bend is None else [
                f"{1e3 * bend[t]['value']:.3f} +/- {1e3 * bend[t]['std']:.3f}"
                for t in flex.TERMS]
            rows.append((mode, *ks, num(res.sigma0_px),
                         num(_worst_camera(res.to_json(), truth_params)),
                         num(grid.rms_px), num(grid.max_px)))
    return rows


def main():
    lines = ["## Board flex", "",
             f"Observation-level blocks, {SEEDS} seeds: 8 sheets (245 x 175 mm, 48 targets) "
             f"bent by k1, k2 uniform in +-{SHEET_FLEX_M * 1e3:g} mm, noise 0.1 px, c 20 % off, "
             "adjusted on the boards with `board_flex: paraboloid` and `off`:", "",
             markdown(("seed", "board_flex", "sigma0 [px]", "outliers removed",
                       "max abs(param - truth) / std", "max abs(k - truth) / std (16 terms)",
                       "RMS std of k [mm]"), _sheets()),
             "", "Rendered ChArUco board (12 x 9 squares of 60 mm) bent by k1 = "
             f"{CHARUCO_FLEX_M[0] * 1e3:g} mm, k2 = {CHARUCO_FLEX_M[1] * 1e3:g} mm, 12 views, "
             "equisolid lens, 1125 x 750 px, `fisheye run`:", "",
             markdown(("board_flex", "k1 [mm]", "k2 [mm]", "sigma0 [px]",
                       "max abs(param - truth) / std", "ray grid RMS [px]",
                       "ray grid max [px]"), _charuco())]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
