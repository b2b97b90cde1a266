"""How the bundle adjustment's cost grows with images and points (bench/peers/scaling.py):
wall time and peak memory per case, each case in its own single-threaded process, and the
log-log slopes. Method: docs/benchmarks.md.
"""

import json
import os
import time

from bench.peers.single_thread import run_module
from bench.peers.tables import loglog_slope, markdown, num

POINTS_FOR_IMAGE_SWEEP = 1000
IMAGES_FOR_POINT_SWEEP = 20
IMAGE_SWEEP = tuple((n, POINTS_FOR_IMAGE_SWEEP, None) for n in (10, 20, 50, 100, 200))
POINT_SWEEP = tuple((IMAGES_FOR_POINT_SWEEP, n, None) for n in (100, 500, 2000, 5000, 25000))
LARGEST = ((200, 25000, 8),)  # both ends at once, 8 rays per point
HEADERS = ("images", "points", "observations", "unknowns", "iterations", "sigma0 px",
           "wall s", "wall s / iteration", "peak RSS MB", "RSS added by adjust MB")


def measure(case):
    args = [str(v) for v in case if v is not None]
    try:
        return json.loads(run_module("bench.peers.scaling", *args).strip().splitlines()[-1])
    except (RuntimeError, ValueError) as err:
        return {"images": case[0], "points": case[1], "error": str(err).splitlines()[0]}


def row(m):
    if "error" in m:
        return [m["images"], m["points"], f"failed: {m['error']}"] + [""] * 7
    per_iteration = m["wall_s"] / max(m["iterations"], 1)
    return [m["images"], m["points"], m["observations"], m["unknowns"], m["iterations"],
            num(m["sigma0_px"]), num(m["wall_s"]), num(per_iteration), num(m["peak_rss_mb"]),
            num(m["adjust_rss_mb"])]


def slopes(results, key, largest=3):
    """Log-log slopes of time per iteration and added memory against results[key], over all
    cases and over the `largest` ones (fixed costs dominate the small cases)."""
    ok = [m for m in results if "error" not in m]

    def fit(cases):
        x = [m[key] for m in cases]
        per_iteration = [m["wall_s"] / max(m["iterations"], 1) for m in cases]
        return (num(loglog_slope(x, per_iteration), 2),
                num(loglog_slope(x, [m["adjust_rss_mb"] for m in cases]), 2),
                num(loglog_slope([m["observations"] for m in cases], per_iteration), 2))
    rows = [[f"all {len(ok)}", *fit(ok)], [f"largest {largest}", *fit(ok[-largest:])]]
    return markdown(("log-log slope over cases", f"time per iteration vs {key}",
                     f"RSS added vs {key}", "time per iteration vs observations"), rows)


def main() -> str:
    start = time.perf_counter()
    load = os.getloadavg()[0]
    images = [measure(c) for c in IMAGE_SWEEP]
    points = [measure(c) for c in POINT_SWEEP]
    largest = [measure(c) for c in LARGEST]
    return "\n\n".join([
        "## Bundle adjustment: cost against images and points",
        "Free-network bundle (all points unknown, ten camera parameters, no data snooping) of "
        "a 12 x 10 x 4 m hall, every visible target measured, 0.1 px noise; the engine's own "
        "start values inside the timed call. One process per case, one BLAS thread; load "
        f"average at the start {load:.1f} on {os.cpu_count()} cores.",
        f"**Images** ({POINTS_FOR_IMAGE_SWEEP} points)\n\n"
        + markdown(HEADERS, [row(m) for m in images]),
        slopes(images, "images"),
        f"**Points** ({IMAGES_FOR_POINT_SWEEP} images)\n\n"
        + markdown(HEADERS, [row(m) for m in points]),
        slopes(points, "points"),
        "**Largest** (200 images, 25,000 points, each measured in 8 images)\n\n"
        + markdown(HEADERS, [row(m) for m in largest]),
        f"_sweep in {time.perf_counter() - start:.0f} s_",
    ]) + "\n"
