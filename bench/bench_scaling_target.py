"""The issue-15 target block alone (1,000 images, 200,000 points, 1.2 million observations),
measured as bench_scaling measures it (a freshly started process, BLAS 2 threads for the
reduced system), so that it can be run by itself on a quiet machine: the sweep of
bench_scaling takes long enough that the machine is rarely quiet for all of it.
"""

import os

from bench.bench_scaling import BLOCK_SWEEP, HEADERS, TARGET, measure, row, verdict
from bench.peers.tables import markdown


def main() -> str:
    load = os.getloadavg()[0]
    case = next(c for c in BLOCK_SWEEP if c[0] == TARGET["images"])
    result = measure(case)
    return "\n\n".join([
        "## Bundle adjustment: the 1,000-image block alone",
        "The largest case of the section above (the same code path and settings), in one "
        f"freshly started process. Load average {load:.1f} at the start and "
        f"{os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores.",
        markdown(HEADERS, [row(result)]),
        verdict([result]),
    ]) + "\n"
