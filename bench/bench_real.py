"""Target measurement on real photographs (tests/data/camcal_dev: six JPEGs of a PhotoModeler
sheet, README there) and the time per full-size image with sensor noise outside the image
circle. `python -m bench real` prints this section.

Guided: the data's own config (input.approximate: PhotoModeler's marks moved by up to 2.5 px),
then its self-calibrating bundle with every measured mark kept (data snooping off), and as
configured (data snooping on). Unguided: detect() alone, every disc matched to the listed
marks within 3 px. Times are CPU seconds of one process with cv2.setNumThreads(1), file
reading excluded, so the load of a shared machine does not enter them.
"""

import dataclasses
import tempfile
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from bench.bench_detect import _block, _rms, _table, size_ratios
from pipeline import config, io
from pipeline.adjust.eccentricity import adjust_block
from pipeline.camera import nominal_camera
from pipeline.detect.detector import detect
from pipeline.detect.imageio import linear_to_srgb8, read_green
from pipeline.match.guided import guide
from pipeline.match.identify import identify
from pipeline.workflow.measure import detect_to_folder

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "camcal_dev"
SPECK_FREE_PX = 10.0  # min_diameter_px of the unguided run: the dots are 18-50 px


def _unguided(det, uv):
    if not det.accepted:
        return 0, 0
    dist = np.hypot(*(det.uv_px[None] - uv[:, None]).transpose(2, 0, 1))
    return int((dist.min(1) < 3).sum()), int((dist.min(0) >= 3).sum())


def _dot_mask(det, uv):
    return np.hypot(*(det.uv_px[None] - uv[:, None]).transpose(2, 0, 1)).min(0) < 3


def _real_rows(cfg, approx):
    rows, reasons, times = [], Counter(), []
    totals = np.zeros(8, int)
    speck_free = dataclasses.replace(cfg.targets, min_diameter_px=SPECK_FREE_PX)
    no_size_test = dataclasses.replace(cfg.targets, min_relative_diameter=0.0)
    dot_ratio, false_ratio = [], []
    for name in approx.image_names():
        pick = np.array([i == name for i in approx.images])
        ids = [i for i, p in zip(approx.ids, pick) if p]
        uv = approx.uv_px[pick]
        green = read_green(DATA / "images" / f"{name}.JPG")
        start = time.process_time()
        det = detect(green, cfg.targets)
        guided = guide(det, ids, uv, green.data, green.valid, cfg.targets)
        times.append(time.process_time() - start)
        reasons.update(why for _, why in guided.missing)
        found, false = _unguided(det, uv)
        found10, false10 = _unguided(detect(green, speck_free), uv)
        off = detect(green, no_size_test)
        found_off, false_off = _unguided(off, uv)
        ratio, dot = size_ratios(off, cfg.targets.min_relative_diameter), _dot_mask(off, uv)
        dot_ratio += list(ratio[dot])
        false_ratio += list(ratio[~dot])
        counts = [len(uv), len(guided.found), found, false, found_off, false_off, found10,
                  false10]
        totals += counts
        rows.append([name, *counts, f"{times[-1]:.2f}"])
    rows.append(["all", *totals, f"{np.mean(times):.2f}"])
    return rows, reasons, totals, (min(dot_ratio), max(false_ratio, default=np.nan))


CORNERS = ("1001", "1002", "1003", "1004")  # the control points: the sheet's corner dots


def _bundle(cfg):
    """The data's bundle with every mark kept, as configured (data snooping), and with every
    mark kept in a free network (inner constraints instead of the corner dots fixed to a
    1 m square): (marks in, [(label, result)], eccentricity corrected)."""
    with tempfile.TemporaryDirectory() as tmp:
        detect_to_folder(dataclasses.replace(cfg, jobs=1), tmp, progress=False)
        obs = io.read_observations(Path(tmp) / "observations.csv")
    ref = io.read_reference(DATA / "reference.csv")
    no_snooping = dataclasses.replace(cfg.adjustment, outlier_rejection=False)
    kept, correction, _ = adjust_block(obs, ref, cfg.camera, no_snooping, cfg.targets)
    snooped, _, _ = adjust_block(obs, ref, cfg.camera, cfg.adjustment, cfg.targets)
    free, _, _ = adjust_block(obs, ref, cfg.camera,
                              dataclasses.replace(no_snooping, datum="free"), cfg.targets)
    return len(obs), [("every measured mark kept (data snooping off)", kept),
                      ("as configured (data snooping at 3.29)", snooped),
                      ("every mark kept, free network (no control datum)", free)], \
        correction is not None


def _corner_shape(result):
    """(largest distance of a corner dot from the corners' best plane, longest minus shortest
    side of their square), both mm, of the adjusted corner dots (free of the network's
    scale, which the reference's start values set)."""
    xyz = dict(zip(result.point_ids, result.points_m))
    c = np.array([xyz[i] for i in CORNERS])  # (0, 1), (1, 1), (0, 0), (1, 0) on the sheet
    rel = c - c.mean(0)
    off_plane = np.abs(rel @ np.linalg.svd(rel)[2][2]).max()
    sides = np.linalg.norm(c[[0, 1, 3, 2]] - c[[1, 3, 2, 0]], axis=1)
    return 1000 * off_plane, 1000 * (sides.max() - sides.min())


def _bundle_row(label, result, n_obs):
    corner = np.isin(np.array(result.point_ids)[result.layout.obs_point], CORNERS)
    error = np.hypot(*result.lin.residual_px.T)
    return [label, n_obs, n_obs - len(result.outliers), f"{result.sigma0_px:.4f}",
            f"{_rms(error[corner]):.3f}", f"{_rms(error[~corner]):.3f}"]


def noisy_copy(path, rng):
    """The render with a camera's noise: shot and read noise everywhere, and outside the image
    circle dark current and read noise (0.006 +- 0.006 linear) where the renderer has black."""
    green = read_green(path)
    lin = green.data.astype(np.float64)
    outside = lin < 0.004
    sigma = np.sqrt(0.002**2 + 2e-5 * lin)
    lin = lin + sigma * rng.normal(0, 1, lin.shape) + outside * (0.006 + 0.006 * rng.normal(
        0, 1, lin.shape))
    return linear_to_srgb8(np.clip(lin, 0, 1))


def _speed_rows():
    block = _block()
    cfg = config.load(block / "config.yaml")
    ref = io.read_reference(block / "reference.csv")
    truth = io.read_observations(block / "truth" / "observations.csv")
    path = sorted((block / "images").glob("img_*"))[0]
    tr = truth.subset([i == path.stem for i in truth.images])
    where = {pid: k for k, pid in enumerate(tr.ids)}
    noisy = noisy_copy(path, np.random.default_rng(0))
    ok, jpeg = cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, 90])
    images = [("render (8-bit PNG)", read_green(path).encoded8()),
              ("+ sensor noise, noise outside the image circle", noisy),
              ("the same as JPEG quality 90", cv2.imdecode(jpeg, cv2.IMREAD_GRAYSCALE))]
    rows = []
    for label, image in images:
        seconds = []
        for _ in range(3):
            start = time.process_time()
            det = detect(image, cfg.targets)
            seconds.append(time.process_time() - start)
        seconds = float(np.median(seconds))
        ident = identify(det.uv_px, det.marker_ids, ref, nominal_camera(cfg.camera), cfg.targets,
                         rng=np.random.default_rng(0))
        err = np.array([np.hypot(*(d.uv_px - tr.uv_px[where[p]])) for d, p in
                        zip(det.accepted, ident.ids) if p is not None and p in where])
        rows.append([label, f"{seconds:.2f}", len(det.rejected), f"{len(err)}/{len(tr)}",
                     f"{_rms(err):.4f}", f"{err.max():.3f}"])
    return block, path, rows


def main():
    cv2.setNumThreads(1)
    cfg = config.load(DATA / "config.yaml")
    approx = io.read_observations(DATA / "approximate.csv")
    rows, reasons, totals, (dot_ratio, false_ratio) = _real_rows(cfg, approx)
    n_obs, bundles, corrected = _bundle(cfg)
    why = "; ".join(f"{n} x {r}" for r, n in reasons.most_common()) or "none"
    out = ["## Real photographs (tests/data/camcal_dev)", "",
           "Six JPEGs (2272 x 1704 px, quality ~50) of a PhotoModeler sheet: black dots 18-50 px "
           "on white paper beside a wooden floor, light falling off, glare, the four corner "
           "dots inside ring marks. Guided: the data's config (PhotoModeler's marks moved by "
           "up to 2.5 px as guides). Unguided: detect() alone, a disc counts as a dot within "
           "3 px of a listed mark; with the defaults, with the size test against the "
           "neighbouring discs off (min_relative_diameter 0), and with min_diameter_px "
           f"{SPECK_FREE_PX:g} (specks, wood grain and print under 10 px are not targets here).",
           "", _table(["image", "listed", "guided: measured", "unguided: dots found",
                       "false discs", "dots found, size test off", "false discs, size test off",
                       f"dots found, min {SPECK_FREE_PX:g} px",
                       f"false discs, min {SPECK_FREE_PX:g} px", "CPU s (detect + guide)"],
                      rows), "",
           f"Not measured: {why}. Unguided: {totals[2] / totals[0]:.1%} of the dots found, "
           f"false discs {totals[3] / totals[0]:.1%} with the defaults; "
           f"{totals[4] / totals[0]:.1%} and {totals[5] / totals[0]:.1%} without the size "
           f"test; {totals[6] / totals[0]:.1%} and {totals[7] / totals[0]:.1%} with "
           f"min_diameter_px {SPECK_FREE_PX:g}. Size test (population.py): a disc's major axis "
           "against the median of its 8 nearest discs', once the discs it rejects are out: "
           f"every dot at least {dot_ratio:.2f}, every false disc at most {false_ratio:.2f}; "
           f"it rejects below {cfg.targets.min_relative_diameter:g}. "
           "Targets: >= 590 of 594 measured, >= 98 % found, <= 1 % false.",
           "", _table(["bundle (perspective, c x0 y0 A1-A3 B1 B2 C1 C2)", "marks in", "kept",
                       "sigma0 px", "corner dots residual RMS px", "other dots residual RMS px"],
                      [_bundle_row(label, r, n_obs) for label, r in bundles]), "",
           f"Eccentricity correction (targets.eccentricity): {'on' if corrected else 'off'}, "
           "as a run does it. "
           "PhotoModeler's own marks give sigma0 0.1479 px in this bundle (README of the data); "
           "a measurement that echoed the guides about 1.3 px. Target: <= 0.140 px, goal 0.130. "
           "The control datum (the corner dots fixed to a flat 1 m square) carries much of it: "
           "snooping removes corner observations first, and in a free network the corner dots "
           "fit like the others: the sheet is not the exact flat square the reference says, "
           "which no measurement of the dots can change (free network: the corner dots lie "
           "up to {:.1f} mm off their common plane, and the square's longest side is {:.1f} mm "
           "longer than its shortest).".format(*_corner_shape(bundles[2][1]))]
    block, path, speed = _speed_rows()
    out += ["", f"Time per 4500 x 3000 image ({block.relative_to(ROOT)}/images/{path.name}), "
            "CPU s of detect() on one core (median of 3); identified discs against the truth:",
            "",
            _table(["image", "detect CPU s", "rejected candidates", "identified/visible",
                    "RMS px", "max px"], speed), "",
            "Target: <= 1.5 s. Candidates outside the lit part of the image (the image circle) "
            "are dropped before any per-candidate work, and ArUco sees that part blanked."]
    return "\n".join(out)


if __name__ == "__main__":
    print(main())
