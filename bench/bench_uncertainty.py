"""Projection uncertainty and calibration differences (issue 14, docs/uncertainty.md):

- Monte Carlo: 50 noise seeds of one room block (10 images, 140 targets, 0.1 px), the spread of
  the projection of fixed camera-frame rays at grid pixels from 30 px off the principal point to
  85 deg, against the first-order prediction from results.json's covariance;
- `fisheye diff` of a calibration with itself, and of equidistant against equisolid fits of one
  block against a direct ray-grid comparison (frames related by the adjustments' own poses);
- the time of an uncertainty map (10 images, 50 x 50 grid), in-process and as a whole process;
- planning: a one-wall target field with and without four images that put it at the edge.
"""

import dataclasses
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.uncertainty_mc import block, direct_ray_grid_rms, monte_carlo, pose_rotation, wall_block
from pipeline import io
from pipeline import results as results_file
from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig
from pipeline.quality.diff import projection_diff
from pipeline.quality.uncertainty import uncertainty_map
from pipeline.use.camera_file import load_cameras

SEEDS = 50
# The case whose 50-seed ratio reaches the band's edge, rerun with more seeds to show
# that it is the sampling error of a 50-sample std (+-10 % one sigma), not a bias.
EXTRA_SEEDS = {("stereographic", 190): 150}
RINGS = ((0, 30), (30, 60), (60, 80), (80, 95))


def _mc_row(model, field, mc):
    r = mc.ratio
    ok = bool((r >= 0.8).all() and (r <= 1.25).all())
    seeds = len(mc.projections)
    # One std of a 50-sample std is ~1 / sqrt(2 (n - 1)): 10 % at 50 seeds, 5 % at 200.
    return (f"| {model} | {field} | {seeds} | {len(r)} | {mc.incidence_deg.min():.1f} - "
            f"{mc.incidence_deg.max():.1f} | {mc.predicted_px.min():.4f} - "
            f"{mc.predicted_px.max():.4f} | {r.min():.3f} - {r.max():.3f} | {np.mean(r):.3f} "
            f"| {'yes' if ok else 'NO'} |")


DISTANCES_M = (1.0, 3.0)


def _monte_carlo_distance():
    lines = ["| model | field [deg] | distance [m] | seeds | pixels | predicted std [px] | "
             "MC spread / predicted, min - max | mean | within 0.8-1.25 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for distance in DISTANCES_M:
        mc = monte_carlo("equisolid", 190, seeds=SEEDS, distance_m=distance)
        r = mc.ratio
        ok = bool((r >= 0.8).all() and (r <= 1.25).all())
        lines.append(f"| equisolid | 190 | {distance:g} | {SEEDS} | {len(r)} | "
                     f"{mc.predicted_px.min():.4f} - {mc.predicted_px.max():.4f} | "
                     f"{r.min():.3f} - {r.max():.3f} | {np.mean(r):.3f} | "
                     f"{'yes' if ok else 'NO'} |")
    return lines


def _monte_carlo():
    lines = ["| model | field [deg] | seeds | pixels | incidence [deg] | predicted std [px] | "
             "MC spread / predicted, min - max | mean | within 0.8-1.25 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for model in ("equisolid", "stereographic"):
        for field in (180, 190):
            extra = EXTRA_SEEDS.get((model, field), 0)
            mc = monte_carlo(model, field, seeds=SEEDS + extra)
            lines.append(_mc_row(model, field, mc.first(SEEDS)))
            if extra:
                lines.append(_mc_row(model, field, mc))
    return lines


def _adjusted(tmp, model):
    b = block("equisolid", 190, np.random.default_rng(1), 0.1)
    camera = dataclasses.replace(b.camera, model=model)
    path = tmp / f"{model}.json"
    io.write_json(path, adjust(b.observations, b.reference, camera, AdjustmentConfig()).to_json())
    return path


def _diffs(tmp):
    a_path, b_path = _adjusted(tmp, "equisolid"), _adjusted(tmp, "equidistant")
    a, b = load_cameras(a_path), load_cameras(b_path)
    lines = ["| comparison | field [deg] | diff RMS [px] | diff max [px] | rotation [deg] | "
             "direct ray-grid RMS [px] | diff / direct |", "|---|---|---|---|---|---|---|"]
    self_diff = projection_diff(a.common, a.common, 90.0, 50)
    lines.append(f"| equisolid with itself | 90 | {self_diff.rms_px:.2e} | "
                 f"{self_diff.max_px:.2e} | {self_diff.rotation_deg:.2e} | 0 | - |")
    for field in (60.0, 90.0):
        d = projection_diff(a.common, b.common, field, 50)
        direct = direct_ray_grid_rms(a.common, b.common, pose_rotation(a, b), field)
        lines.append(f"| equisolid vs equidistant, one block | {field:.0f} | {d.rms_px:.4f} | "
                     f"{d.max_px:.4f} | {d.rotation_deg:.5f} | {direct:.4f} | "
                     f"{d.rms_px / direct:.3f} |")
    return lines, a_path


def _timing(results_path):
    results = results_file.read(results_path)
    inproc = []
    for _ in range(5):
        start = time.perf_counter()
        umap = uncertainty_map(results, 50)
        inproc.append(time.perf_counter() - start)
    whole, cpu = [], []
    for _ in range(3):
        start, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-m", "pipeline", "uncertainty", str(results_path),
                        "--out", str(results_path.parent / "u")], check=True, capture_output=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        whole.append(time.perf_counter() - start)
        cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return ["| task | grid pixels | wall seconds (median) | CPU seconds | target [s] |",
            "|---|---|---|---|---|",
            f"| uncertainty map, in-process | {len(umap.std_px)} | "
            f"{statistics.median(inproc):.3f} | - | <= 2 |",
            f"| `fisheye uncertainty` whole process (start-up, CSV, contour PNG) | "
            f"{len(umap.std_px)} | {statistics.median(whole):.2f} | "
            f"{statistics.median(cpu):.2f} | <= 2 |"]


def planning_rings(edge_images, seed=3):
    """Median projection std (at infinity) per incidence ring of the wall block."""
    b = wall_block(np.random.default_rng(seed), edge_images)
    results = adjust(b.observations, b.reference, b.camera, AdjustmentConfig()).results()
    umap = uncertainty_map(results, 50, max_incidence_deg=95.0)
    a = umap.grid.incidence_deg
    medians = [float(np.median(umap.std_px[(a >= lo) & (a < hi)])) for lo, hi in RINGS]
    return len(b.image_names), results.max_incidence_deg, medians


def _planning():
    head = " | ".join(f"{lo}-{hi} deg" for lo, hi in RINGS)
    lines = [f"| block | images | calibrated field [deg] | median std [px]: {head} |",
             "|---|---|---|" + "---|" * len(RINGS)]
    for edge, label in ((False, "one wall, face-on"), (True, "+ 4 images, wall at the edge")):
        n, field, medians = planning_rings(edge)
        lines.append(f"| {label} | {n} | {field:.1f} | "
                     + " | ".join(f"{m:.3f}" for m in medians) + " |")
    return lines


def main():
    with tempfile.TemporaryDirectory() as tmp:
        diff_lines, results_path = _diffs(Path(tmp))
        timing = _timing(results_path)
    lines = ["## Projection uncertainty and calibration differences", "",
             f"Monte Carlo, {SEEDS} noise seeds of one room block (10 images, 140 targets, "
             "0.1 px noise, all 10 parameters, free network), rays fixed in the camera frame "
             "at grid pixels from 30 px off the principal point to 85 deg:", "",
             *_monte_carlo(), "",
             f"A {SEEDS}-sample std scatters by about 1 / sqrt(2 ({SEEDS} - 1)) = "
             f"{100 / np.sqrt(2 * (SEEDS - 1)):.0f} % (one sigma) at each pixel, so the "
             "0.8-1.25 band is about two sigmas wide on either side; over a few hundred "
             "correlated pixels a crossing of its edge is to be expected now and then. The "
             "case that crosses it is rerun with more seeds (same first seeds) to tell that "
             "sampling error from a bias.", "",
             "The same with `--distance`: the ray's point at that distance, tied to the room "
             "through every image's pose (mrcal's mean-pcam), moved by each solution's poses "
             "and projected with its camera:", "", *_monte_carlo_distance(), "",
             "`fisheye diff` (50 x 50 grid):", "", *diff_lines, "",
             "Time of an uncertainty map, 10-image block, 50 x 50 grid:", "", *timing, "",
             "Planning: one wall of 135 targets, projection std at infinity by incidence "
             "(fields up to 95 deg):", "", *_planning(), "",
             "Machine: 2 cores, shared."]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
