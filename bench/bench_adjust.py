"""Adjustment engine timings: the two scale targets of issue 4.

- small: a 10-image, 141-point room block with all 10 camera parameters, `fisheye adjust`
  as a whole process (Python start-up, csv reading, adjustment, data snooping, results.json);
- large: 60 images, 25,000 points, 90,000 observations (a real photogrammetric block),
  in-process, without and with data snooping.
"""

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


def _small(rows):
    block = room_block(np.random.default_rng(0), n_points=141, noise_px=0.1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        io.write_observations(tmp / "observations.csv", block.observations)
        io.write_reference(tmp / "reference.csv", block.reference)
        (tmp / "config.yaml").write_text(CONFIG, encoding="utf-8")
        times = []
        for _ in range(5):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "pipeline", "adjust", str(tmp / "config.yaml")],
                           check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        out = io.read_json(tmp / "out" / "results.json")
    rows.append(("10 images, 141 points, whole process", len(out["images"]), len(out["points"]),
                 out["n_image_points"], out["n_unknowns"], out["iterations"],
                 out["sigma0_px"], statistics.median(times), "< 1"))


def _large(rows):
    block = hall_block(np.random.default_rng(0))
    for snooping in (False, True):
        settings = AdjustmentConfig(outlier_rejection=snooping)
        start = time.perf_counter()
        result = adjust(block.observations, block.reference, block.camera, settings)
        seconds = time.perf_counter() - start
        out = result.to_json()
        label = "60 images, 25,000 points" + (", data snooping" if snooping else "")
        rows.append((label, len(out["images"]), len(out["points"]), out["n_image_points"],
                     out["n_unknowns"], out["iterations"], out["sigma0_px"], seconds, "< 30"))


def main():
    rows = []
    _small(rows)
    _large(rows)
    lines = ["## Adjustment engine", "",
             "| block | images | points | image points | unknowns | iterations | sigma0 [px] "
             "| seconds | target [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for label, n_img, n_pts, n_obs, n_unk, its, s0, sec, target in rows:
        lines.append(f"| {label} | {n_img} | {n_pts} | {n_obs} | {n_unk} | {its} | {s0:.4f} "
                     f"| {sec:.2f} | {target} |")
    lines.append("")
    lines.append("Equisolid camera, all 10 parameters, free network, noise 0.1 px; the large "
                 "block's observations are thinned at random to 90,000 (at least 2 rays a "
                 "point). Machine: 2 cores, shared.")
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
