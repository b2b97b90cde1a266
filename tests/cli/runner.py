"""The one way tests run `fisheye` as a user does: a separate process, output captured."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def fisheye(*args, cwd=ROOT):
    """`python -m pipeline ARGS...` -> CompletedProcess (returncode, stdout, stderr as text)."""
    return subprocess.run([sys.executable, "-m", "pipeline", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)
