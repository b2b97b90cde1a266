"""A ChArUco board, 20 views, the paper's 180-degree equisolid lens (docs/charuco.md).

`python -m bench charuco` renders configs/synth_charuco.yaml into build/synth_charuco once
(2250 x 1500 px, 16 um pixels: the paper's lens geometry), then:

- corners: cv2.aruco's ChArUco detection alone (its own subpixel refinement) against the
  corners of `fisheye run` (cv2.aruco, re-measured in green, then re-found through the nominal
  and the calibrated camera), by truth incidence: found, RMS error against the truth
  projection, found farther than 1 px from it, and the RMS of error / reported std;
- calibration: `fisheye run` with targets.charuco and no reference (the board is the object
  frame) for each of our fisheye models, and cv2.fisheye.calibrate (defaults, the nominal K as
  its guess, bench/peers/opencv_fisheye.py's flags) on the same corners, limited to those it
  can use: truth incidence below 89.5 deg, lowered as a user would until it runs. Ray-grid
  error against the truth lens (bench/peers/accuracy.py: rays 0-85 deg after the best rotation).
"""

import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml

from bench.peers.accuracy import grid_error, truth_lens
from bench.peers.opencv_fisheye import FLAGS, INCIDENCE_LIMITS_DEG, lens
from bench.peers.planar import opencv_error
from bench.peers.result import to_opencv_frame
from bench.peers.tables import markdown, num
from pipeline import io
from pipeline import results as results_file
from pipeline.camera import Camera, image_centre_px
from pipeline.detect.charuco import aruco_corners
from pipeline.detect.charuco_board import Board
from pipeline.detect.imageio import read_green
from pipeline.synth.charuco import write_charuco_block
from pipeline.synth.config import load_synth_config
from pipeline.workflow.run import run_config

ROOT = Path(__file__).parents[1]
CONFIG = ROOT / "configs" / "synth_charuco.yaml"
BLOCK = ROOT / "build" / "synth_charuco"
MODELS = ("equisolid", "equidistant", "stereographic")
BANDS_DEG = ((0, 60), (60, 75), (75, 85), (85, 90))
GRID_DEG = 85.0


def _block():
    if not (BLOCK / "truth" / "camera.json").exists() or len(list(BLOCK.glob("images/*"))) < 20:
        write_charuco_block(load_synth_config(CONFIG), BLOCK)
    cfg = load_synth_config(CONFIG)
    truth = io.read_json(BLOCK / "truth" / "camera.json")
    camera = Camera.from_parameters(truth["model"], truth["width_px"], truth["height_px"],
                                    truth["pixel_size_mm"], truth["parameters"])
    return cfg, camera, io.read_observations(BLOCK / "truth" / "observations.csv")


def _truth_table(truth):
    return {(i, p): (uv, float(a)) for i, p, uv, a in
            zip(truth.images, truth.ids, truth.uv_px, truth.extra["incidence_deg"])}


def _plain(board, images):
    """Observations of cv2.aruco alone."""
    names, ids, uv = [], [], []
    for path in images:
        number, corners, _ = aruco_corners(read_green(path), board, 12.0)
        names += [path.stem] * len(number)
        ids += [f"c{n}" for n in number]
        uv.append(corners)
    uv = np.concatenate(uv)
    return io.Observations(tuple(names), tuple(ids), uv, np.full_like(uv, np.nan), {})


def _corner_rows(label, obs, table):
    err, inc, ratio, extra = [], [], [], 0
    for k, key in enumerate(zip(obs.images, obs.ids)):
        if key not in table:
            extra += 1
            continue
        err.append(np.linalg.norm(obs.uv_px[k] - table[key][0]))
        inc.append(table[key][1])
        ratio.append((obs.uv_px[k] - table[key][0]) / obs.sigma_px[k])
    err, inc, ratio = np.array(err), np.array(inc), np.array(ratio)
    rows = []
    for lo, hi in BANDS_DEG:
        n_truth = sum(lo <= a < hi for _, a in table.values())
        pick = (inc >= lo) & (inc < hi)
        e, r = err[pick], ratio[pick]
        rows.append((label, f"{lo}-{hi}", n_truth, int(pick.sum()),
                     num(np.sqrt(np.mean(e**2)), 3) if e.size else "-", int((e > 1.0).sum()),
                     num(np.sqrt(np.nanmean(r**2)), 2) if r.size and np.isfinite(r).any()
                     else "-"))
    return rows, extra


def _ours(model, folder, refind=True):
    """results.json of `fisheye run` on the block with `model` (None and the reason if it
    failed); refind False: cv2.aruco's corners only (re-measured in green)."""
    data = yaml.safe_load((BLOCK / "config.yaml").read_text())
    data["camera"]["model"] = model
    data["targets"]["charuco"]["refind"] = refind
    data["input"]["images"] = str(BLOCK / "images")
    label = model if refind else f"{model}_aruco"
    data["output"]["dir"] = str(folder / label)
    path = folder / f"{label}.yaml"
    path.write_text(yaml.safe_dump(data))
    summary = run_config(path)
    if summary.status != "ok":
        return None, summary.message
    return results_file.read(folder / label / "results.json"), ""


def _rays(project_cv):
    return lambda rays: project_cv(to_opencv_frame(rays))


def _opencv(obs, table, board, truth):
    """cv2.fisheye.calibrate on the corners below the first incidence limit that runs."""
    size = (truth.width_px, truth.height_px)
    f = 8.0 / truth.pixel_size_mm
    cu, cv = image_centre_px(truth.width_px, truth.height_px)
    errors = []
    for limit in INCIDENCE_LIMITS_DEG:
        objects, images = [], []
        for name in obs.image_names():
            pick = [k for k, (i, p) in enumerate(zip(obs.images, obs.ids))
                    if i == name and (i, p) in table and table[(i, p)][1] < limit]
            if len(pick) < 8:
                continue
            objects.append(board.corners_m[[int(obs.ids[k][1:]) for k in pick]]
                           .reshape(1, -1, 3).astype(np.float64))
            images.append(obs.uv_px[pick].reshape(1, -1, 2).astype(np.float64))
        k0 = np.array([[f, 0, cu], [0, f, cv], [0, 0, 1.0]])
        try:
            rms, K, D, _, _ = cv2.fisheye.calibrate(objects, images, size, k0, np.zeros((4, 1)),
                                                    flags=FLAGS)
        except cv2.error as err:
            errors.append(f"{limit:g} deg: {opencv_error(err)}")
            continue
        return _rays(lens(K, D)), limit, sum(o.shape[1] for o in objects), float(rms), errors
    return None, None, 0, float("nan"), errors


def main():
    cfg, truth, truth_obs = _block()
    board = Board(cfg.charuco.board)
    images = sorted((BLOCK / "images").glob("*.png"))
    table = _truth_table(truth_obs)
    corner_rows, cal_rows = [], []
    plain = _plain(board, images)
    rows, extra_plain = _corner_rows("cv2.aruco alone", plain, table)
    corner_rows += rows
    with tempfile.TemporaryDirectory() as tmp:
        ours_obs = None
        runs = [(m, True) for m in MODELS] + [("equisolid", False)]
        for model, refind in runs:
            label = f"ours, {model}" + ("" if refind else ", cv2.aruco's corners only")
            result, message = _ours(model, Path(tmp), refind)
            if result is None:
                cal_rows.append((label, "-", "-", "-", "-", message[:80]))
                continue
            g = grid_error(truth_lens(result.camera_model()), truth, GRID_DEG)
            folder = Path(tmp) / (model if refind else f"{model}_aruco")
            obs = io.read_observations(folder / "observations.csv")
            cal_rows.append((label, len(obs), num(result.sigma0_px, 3), num(g.rms_px, 3),
                             num(g.max_px, 3), f"variance factor {result.variance_factor:.2f}"))
            if model == "equisolid" and refind:
                ours_obs = obs
        rows, extra_ours = _corner_rows("fisheye run (re-found)", ours_obs, table)
        corner_rows += rows
        for label, obs in (("cv2.fisheye.calibrate, our corners", ours_obs),
                           ("cv2.fisheye.calibrate, cv2.aruco corners", plain)):
            fit, limit, n, rms, errors = _opencv(obs, table, board, truth)
            if fit is None:
                cal_rows.append((label, "-", "-", "-", "-", "; ".join(errors)[:120]))
                continue
            g = grid_error(fit, truth, GRID_DEG)
            note = f"corners below {limit:g} deg incidence" + (
                f"; failed first at {', '.join(e.split(':')[0] for e in errors)}" if errors else "")
            cal_rows.append((label, n, num(rms, 3), num(g.rms_px, 3), num(g.max_px, 3), note))
    lines = ["## ChArUco board, 20 views, 180-degree equisolid lens", "",
             f"Rendered block ({truth.width_px} x {truth.height_px} px, "
             f"{cfg.charuco.board.squares_x} x {cfg.charuco.board.squares_y} squares of "
             f"{cfg.charuco.board.square_m * 1000:g} mm, configs/synth_charuco.yaml), corners by "
             "truth incidence (error against the truth projection):", "",
             markdown(("corners", "incidence [deg]", "truth", "found", "RMS error [px]",
                       "> 1 px", "RMS error / std"), corner_rows), "",
             f"Corners not in the truth (false): cv2.aruco {extra_plain}, ours {extra_ours}.",
             "", f"Calibration, ray-grid error against the truth lens (0-{GRID_DEG:g} deg after "
             "the best rotation):", "",
             markdown(("method", "corners", "sigma0 / RMS [px]", "ray grid RMS [px]",
                       "ray grid max [px]", "note"), cal_rows)]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
