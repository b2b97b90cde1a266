"""How the bundle adjustment's cost grows with images, points and observations
(bench/peers/scaling.py): wall and CPU time and peak memory per case, each case in its own
freshly started process, and the log-log slopes; up to the issue-15 target block of 1,000
images, 200,000 points and 1.2 million observations (<= 120 s, <= 4 GB on 2 cores).
Method: docs/benchmarks.md. Bench only: `make test` never runs these cases.
"""

import json
import os
import time

from bench.peers.single_thread import run_module
from bench.peers.tables import loglog_slope, markdown, num

RAYS = 6  # each point measured in (at most) 6 images, as in the target block
IMAGE_SWEEP = tuple((n, 10000, RAYS) for n in (25, 50, 100, 200, 400))
POINT_SWEEP = tuple((100, n, RAYS) for n in (5000, 10000, 25000, 50000, 100000))
BLOCK_SWEEP = tuple((n, 200 * n, RAYS) for n in (60, 125, 250, 500, 1000))
TARGET = {"images": 1000, "wall_s": 120.0, "peak_mb": 4096.0}
HEADERS = ("images", "points", "observations", "unknowns", "S fill", "iterations",
           "sigma0 px", "wall s", "CPU s", "wall s / iteration", "peak RSS MB",
           "RSS added by adjust MB")


def measure(case, threads=2):
    args = [str(v) for v in case if v is not None]
    try:
        out = run_module("bench.peers.scaling", *args, threads=threads, timeout_s=3600)
        return json.loads(out.strip().splitlines()[-1])
    except (RuntimeError, ValueError) as err:
        return {"images": case[0], "points": case[1], "error": str(err).splitlines()[0]}


def row(m):
    if "error" in m:
        return [m["images"], m["points"], f"failed: {m['error']}"] + [""] * (len(HEADERS) - 3)
    per_iteration = m["wall_s"] / max(m["iterations"], 1)
    return [m["images"], m["points"], m["observations"], m["unknowns"], num(m["pair_fill"], 2),
            m["iterations"], num(m["sigma0_px"]), num(m["wall_s"]), num(m["cpu_s"]),
            num(per_iteration), num(m["peak_rss_mb"]), num(m["adjust_rss_mb"])]


def slopes(results, key, largest=3):
    """Log-log slopes of wall time per iteration and of the added memory against
    results[key], over all cases and over the `largest` ones (fixed costs dominate the
    small cases)."""
    ok = [m for m in results if "error" not in m]

    def fit(cases):
        x = [m[key] for m in cases]
        per_iteration = [m["wall_s"] / max(m["iterations"], 1) for m in cases]
        return (num(loglog_slope(x, per_iteration), 2),
                num(loglog_slope(x, [m["adjust_rss_mb"] for m in cases]), 2))
    rows = [[f"all {len(ok)}", *fit(ok)], [f"largest {largest}", *fit(ok[-largest:])]]
    return markdown(("log-log slope over cases", f"time per iteration vs {key}",
                     f"RSS added vs {key}"), rows)


def verdict(results):
    big = [m for m in results if m.get("images") == TARGET["images"]]
    if not big or "error" in big[0]:
        return f"**Target block: failed** ({big[0]['error'] if big else 'not run'})"
    m = big[0]
    good = m["wall_s"] <= TARGET["wall_s"] and m["peak_rss_mb"] <= TARGET["peak_mb"]
    return (f"**Target block** ({m['images']} images, {m['points']} points, "
            f"{m['observations']} observations): {num(m['wall_s'])} s wall "
            f"({num(m['cpu_s'])} s CPU), peak {num(m['peak_rss_mb'])} MB against <= "
            f"{TARGET['wall_s']:g} s and <= {TARGET['peak_mb']:g} MB: "
            f"{'yes' if good else '**no**'}.")


def main() -> str:
    start = time.perf_counter()
    load = os.getloadavg()[0]
    images = [measure(c) for c in IMAGE_SWEEP]
    points = [measure(c) for c in POINT_SWEEP]
    blocks = [measure(c) for c in BLOCK_SWEEP]
    return "\n\n".join([
        "## Bundle adjustment: cost against images, points and observations",
        "Free-network bundle (all points unknown, ten camera parameters, no data snooping) of "
        f"a 12 x 10 x 4 m hall, each target measured in at most {RAYS} random images of those "
        "that see it, 0.1 px noise; the engine's own start values inside the timed call. Each "
        "case in a freshly started process (peak RSS: VmHWM of that process, reset after the "
        "block is built; 'added' is over its RSS before adjust()). BLAS: 1 thread, 2 for the "
        "factorisation of a reduced system of 2,000 unknowns or more. 'S fill': the share of "
        f"image pairs that share points (blocks of the reduced system). Load average at the "
        f"start {load:.1f} on {os.cpu_count()} cores (the machine is shared: wall time "
        "includes waiting for a core, CPU time does not).",
        "**Images** (10,000 points)\n\n" + markdown(HEADERS, [row(m) for m in images]),
        slopes(images, "images"),
        "**Points** (100 images)\n\n" + markdown(HEADERS, [row(m) for m in points]),
        slopes(points, "points"),
        "**Whole blocks** (200 points per image)\n\n"
        + markdown(HEADERS, [row(m) for m in blocks]),
        slopes(blocks, "observations"),
        verdict(blocks),
        f"_sweep in {time.perf_counter() - start:.0f} s_",
    ]) + "\n"
