"""Calibrators side by side on the same synthetic room observations: ours, cv2.fisheye,
cv2.omnidir and a hand-written scipy least_squares fit; then detection timing.

Method: docs/benchmarks.md. `python -m bench peers` prints this section.
"""

import time

from bench.peers import compare
from bench.peers.scenario import GRID_SPACING_M, STATIONS


def main() -> str:
    start = time.perf_counter()
    records = compare.run()
    elapsed = time.perf_counter() - start
    parts = [
        "## Calibrators side by side",
        f"Synthetic 4 x 5 x 3 m room, targets on ceiling and walls every ~{GRID_SPACING_M} m, "
        f"{len(STATIONS)} stations, noise 0.1 px, ~15 % of the points held out, seeds "
        f"{', '.join(map(str, compare.SEEDS))}. Every method gets the same observations and the "
        "same known 3D points; the OpenCV calibrators get them as one planar view per room face "
        "and image. RMS values are over seeds; grid and held-out numbers are pixel distances "
        "|uv_fit - uv_truth|, reprojection RMS is per coordinate. Wall time: the fit call only.",
        compare.accuracy_table(records),
        "### Goals",
        compare.goal_table(records),
        f"_{len(records)} fits in {elapsed:.0f} s_",
    ]
    return "\n\n".join(parts) + "\n"
