"""The harness of `python -m bench faults`: run `python -m pipeline` as a user would, watch
its process tree (peak resident memory summed over the tree, sampled every 0.05 s; the most
processes at once; those still running 20 s after it ended) and describe what it left."""

import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from bench.processes import descendants, running, tree_rss_bytes, wait_for

ROOT = Path(__file__).parents[1]
SAMPLE = ROOT / "sample_images"
CAMERA = {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012}
CALIBRATION = ("results.json", "report.html", "comparison.csv", "comparison.md", "compare",
               "camera.json")


@dataclass
class Outcome:
    code: int
    stderr: str
    stdout: str
    seconds: float
    peak_mb: float
    processes: int       # most processes in the tree at once
    left_running: int    # of them, still running 20 s after the command ended


def fisheye(args, cwd=ROOT, kill_when=None, signum=signal.SIGTERM):
    """Run `python -m pipeline ARGS` and watch its process tree; with kill_when, send signum
    once kill_when() is true."""
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen, peak, most, done = set(), 0, 0, threading.Event()

    def watch():
        nonlocal peak, most
        while not done.is_set():
            tree = descendants(proc.pid)
            seen.update(tree)
            most = max(most, len(tree) + 1)
            peak = max(peak, tree_rss_bytes(proc.pid))
            time.sleep(0.05)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    if kill_when is not None:
        wait_for(lambda: kill_when() or proc.poll() is not None, timeout=600)
        if proc.poll() is None:
            proc.send_signal(signum)
    out, err = proc.communicate(timeout=1800)
    seconds = time.perf_counter() - start
    done.set()
    watcher.join()
    wait_for(lambda: not any(running(p) for p in seen), timeout=20)
    left = sum(running(p) for p in seen)
    return Outcome(proc.returncode, err, out, seconds, peak / 2**20, most, left)


def write_yaml(path, data):
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def observation_config(folder, out, **top):
    data = {"camera": dict(CAMERA),
            "input": {"observations": str(SAMPLE / "truth" / "observations.csv"),
                      "reference": str(SAMPLE / "reference.csv")},
            "adjustment": {"parameters": ["c", "x0", "y0", "A1", "A2"]},
            "report": {"compare": False, "overlays": False},
            "compare": {"models": ["equisolid"], "adjustments": ["resection"]},
            "output": {"dir": str(out)}}
    for key, value in top.items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return write_yaml(folder / f"{out.name}.yaml", data)


def image_config(folder, out, images=SAMPLE / "images", **top):
    data = {"camera": dict(CAMERA), "targets": {"dot_diameter_m": 0.03},
            "input": {"images": str(images), "reference": str(SAMPLE / "reference.csv")},
            "report": {"compare": False, "overlays": False}, "jobs": 2,
            "output": {"dir": str(out)}, **top}
    return write_yaml(folder / f"{out.name}.yaml", data)


def temp_files(folder):
    return sum(".tmp-" in p.name for p in Path(folder).rglob("*"))


def stale(out):
    return [n for n in CALIBRATION if (Path(out) / n).exists()]


def left_text(outcome, folder, extra=""):
    parts = [f"{outcome.left_running} processes", f"{temp_files(folder)} temp files"]
    return ", ".join(parts + ([extra] if extra else []))


def row(case, command, outcome, left):
    # The last line of our own (indented lines are a warning's source excerpt); a warning of
    # the resource tracker, which cleans up after a parent killed outright, without its path.
    lines = [line for line in outcome.stderr.strip().splitlines() if not line[:1].isspace()]
    message = (lines or ["-"])[-1].split("UserWarning: ")[-1].replace("|", "/")
    return [case, f"`{command}`", str(outcome.code), message, f"{outcome.seconds:.1f}",
            f"{outcome.peak_mb:.0f}", left]


def table(rows, header=("case", "command", "exit", "message (last stderr line)", "seconds",
                         "peak MB", "left behind")):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(map(str, r)) + " |" for r in rows])
