"""Adjustment engine timings: the scale targets of issues 4 and 15.

- small: a 10-image, 141-point room block with all 10 camera parameters, `fisheye adjust`
  as a whole process (Python start-up, csv reading, adjustment, data snooping, results.json
  and points.csv);
- large: 60 images, 25,000 points, 90,000 observations (a real photogrammetric block), the
  same whole process as configured by default (data snooping, eccentricity correction) and
  as the plain job of the issue-15 target (neither: 3 s on one core), and in-process
  without and with data snooping.

Whole-process rows give the wall time and the CPU time of the child process (the machine is
shared: wall time includes waiting for a core).
"""

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline import io
from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig
from tests.blocks import hall_block, room_block

CONFIG = """camera: {model: equisolid, c_mm: 8.0}
input: {observations: observations.csv, reference: reference.csv}
output: {dir: out}
"""
PLAIN = CONFIG + """adjustment: {outlier_rejection: false}
targets: {eccentricity: off}
"""


def _child_cpu_s():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _whole_process(rows, label, block, target, repeats, config=CONFIG):
    """`fisheye adjust` on the block's csv files in a child process, one BLAS thread, with
    the pipeline's bytecode cached as an installed package has it (pip compiles it): with
    PYTHONDONTWRITEBYTECODE set, as in some shells, each run compiles ~90 modules again
    (~0.07 s), so the child runs without it and the first run writes the cache."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        io.write_observations(tmp / "observations.csv", block.observations)
        io.write_reference(tmp / "reference.csv", block.reference)
        (tmp / "config.yaml").write_text(config, encoding="utf-8")
        walls, cpus = [], []
        for _ in range(repeats):
            start, cpu = time.perf_counter(), _child_cpu_s()
            subprocess.run([sys.executable, "-m", "pipeline", "adjust", str(tmp / "config.yaml")],
                           check=True, capture_output=True, env=env)
            walls.append(time.perf_counter() - start)
            cpus.append(_child_cpu_s() - cpu)
        out = io.read_json(tmp / "out" / "results.json")
    rows.append((label, len(out["images"]), len(out["points"]), out["n_image_points"],
                 out["n_unknowns"], out["iterations"], out["sigma0_px"],
                 statistics.median(walls), statistics.median(cpus), target))


def _small(rows):
    block = room_block(np.random.default_rng(0), n_points=141, noise_px=0.1)
    _whole_process(rows, "10 images, 141 points, whole process", block, "< 1", 5)


def _large(rows):
    block = hall_block(np.random.default_rng(0))
    _whole_process(rows, "60 images, 25,000 points, whole process (data snooping, "
                   "eccentricity correction)", block, "", 3)
    _whole_process(rows, "60 images, 25,000 points, whole process (no data snooping, no "
                   "eccentricity correction)", block, "<= 3 (CPU)", 3, PLAIN)
    for snooping in (False, True):
        settings = AdjustmentConfig(outlier_rejection=snooping)
        start, cpu = time.perf_counter(), time.process_time()
        result = adjust(block.observations, block.reference, block.camera, settings)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
        out = result.to_json()
        label = "60 images, 25,000 points, adjust()" + (", data snooping" if snooping else "")
        rows.append((label, len(out["images"]), len(out["points"]), out["n_image_points"],
                     out["n_unknowns"], out["iterations"], out["sigma0_px"], seconds, cpu,
                     "< 30"))


def main():
    rows = []
    _small(rows)
    _large(rows)
    lines = ["## Adjustment engine", "",
             "| block | images | points | image points | unknowns | iterations | sigma0 [px] "
             "| wall s | CPU s | target [s] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for label, n_img, n_pts, n_obs, n_unk, its, s0, sec, cpu, target in rows:
        lines.append(f"| {label} | {n_img} | {n_pts} | {n_obs} | {n_unk} | {its} | {s0:.10f} "
                     f"| {sec:.2f} | {cpu:.2f} | {target} |")
    lines.append("")
    lines.append("Equisolid camera, all 10 parameters, free network, noise 0.1 px; the large "
                 "block's observations are thinned at random to 90,000 (at least 2 rays a "
                 "point). Machine: 2 cores, shared; load average at the end "
                 f"{os.getloadavg()[0]:.1f}.")
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
