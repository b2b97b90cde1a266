"""Run a benchmark module in a child process with one thread for BLAS and OpenCV.

The machine is shared and has two cores: multi-threaded BLAS under load slows the dense
scipy baseline by an order of magnitude from one run to the next, while OpenCV and our
engine barely use threads. One thread each gives every method the same conditions and
numbers that repeat.
"""

import os
import subprocess
import sys
from pathlib import Path

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
ROOT = Path(__file__).resolve().parents[2]


def run_module(module, *args, timeout_s=1800, threads=1):
    """stdout of `python -m module args` in a fresh process with `threads` threads (one by
    default); raises with its stderr on failure."""
    env = dict(os.environ, **{name: str(threads) for name in THREAD_VARIABLES})
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    done = subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout_s)
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-5:])
        raise RuntimeError(f"python -m {module} failed ({done.returncode}):\n{tail}")
    return done.stdout


def limit_opencv_threads():
    import cv2

    cv2.setNumThreads(1)
