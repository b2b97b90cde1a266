"""Faults and hostile inputs (issue 16): every case run as a user would, each a fresh
`python -m pipeline` process on the sample block, with what it leaves behind.

`python -m bench faults` prints the table and rewrites the generated block of
docs/robustness.md. Peak memory is the largest sum of resident memory over the process tree
(the command and its workers), sampled every 0.05 s; "left" counts what remains afterwards:
processes of the tree still running 20 s after the command ended, temporary files (.tmp-)
anywhere in the case's folder, and stale calibration outputs.
"""

import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from bench.processes import descendants, running, tree_rss_bytes, wait_for

ROOT = Path(__file__).parents[1]
SAMPLE = ROOT / "sample_images"
DOC = ROOT / "docs" / "robustness.md"
BEGIN, END = "<!-- bench_faults: begin (generated) -->", "<!-- bench_faults: end -->"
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
    message = (outcome.stderr.strip().splitlines() or ["-"])[-1].replace("|", "/")
    return [case, f"`{command}`", str(outcome.code), message, f"{outcome.seconds:.1f}",
            f"{outcome.peak_mb:.0f}", left]


def case_alias_bomb(tmp):
    from tests.config.test_hostile_config import alias_bomb

    path = tmp / "bomb.yaml"
    path.write_text(alias_bomb(levels=9), encoding="utf-8")
    outcome = fisheye(["run", path], cwd=tmp)
    return [row("1 YAML alias bomb (9 levels, 426 bytes)", "fisheye run bomb.yaml", outcome,
                left_text(outcome, tmp, f"{len(list(tmp.iterdir())) - 1} other files"))]


def case_huge_sensor(tmp):
    config = observation_config(tmp, tmp / "big", camera={"width_px": 100000,
                                                          "height_px": 100000})
    outcome = fisheye(["adjust", config])
    return [row("2 adjust, width/height_px 100000", "fisheye adjust big.yaml", outcome,
                left_text(outcome, tmp, f"results.json: {(tmp / 'big/results.json').exists()}"))]


def case_batch(tmp):
    (tmp / "taken").write_text("a file\n", encoding="utf-8")
    bad = observation_config(tmp, tmp / "taken")
    good = observation_config(tmp, tmp / "good")
    outcome = fisheye(["run", bad, good])
    ran = "good ok in summary" if "| ok |" in outcome.stdout else "good did NOT run"
    return [row("3 batch, bad output.dir is a file", "fisheye run bad.yaml good.yaml",
                outcome, left_text(outcome, tmp, ran))]


def case_kill(tmp, reference):
    rows = []
    for name, signum in (("TERM", signal.SIGTERM), ("KILL", signal.SIGKILL)):
        out = tmp / f"kill_{name.lower()}"
        config = image_config(tmp, out)
        outcome = fisheye(["run", config], kill_when=lambda o=out: len(
            list(o.glob(".cache/detect-*/images/*.json"))) >= 3, signum=signum)
        archived = len(list(out.glob(".cache/detect-*/images/*.json")))
        rows.append(row(f"4 kill -{name} during detection (10 images, jobs 2)",
                        f"kill -{name} fisheye run", outcome,
                        left_text(outcome, out, f"{archived} images archived")))
        rerun = fisheye(["run", config])
        log = (out / "run.log").read_text(encoding="utf-8")
        resumed = next((line.split("detection: ")[1].split(" from ")[0]
                        for line in log.splitlines() if "images resumed" in line), "none")
        same = all((out / n).is_file() and (out / n).read_bytes() == (reference / n).read_bytes()
                   for n in ("observations.csv", "results.json"))
        rows.append(row(f"4 rerun after kill -{name}", "fisheye run", rerun,
                        left_text(rerun, out, f"{resumed}; outputs equal an uninterrupted "
                                  f"run's: {same}")))
    return rows


def case_failed_rerun(tmp):
    out = tmp / "rerun"
    ok = fisheye(["run", observation_config(tmp, out, report={"compare": True})])
    exported = fisheye(["export", out / "results.json", "--to", "json",
                        "--out", out / "camera.json"])
    before = stale(out)
    outcome = fisheye(["run", observation_config(tmp, out, report={"compare": True},
                                                 adjustment={"max_iterations": 1})])
    assert ok.code == 0 and exported.code == 0, (ok.stderr, exported.stderr)
    return [row("5 failed rerun (not converged) in a finished run's folder",
                "fisheye run (max_iterations 1)", outcome,
                left_text(outcome, out, f"calibration files {len(before)} before, "
                          f"{len(stale(out))} after"))]


def case_export(tmp):
    from tests.use.scenes import write_results
    from tests.use.test_export import NARROW

    results = write_results(tmp / "results.json", NARROW)
    (tmp / "exports").mkdir()
    unwritable = "/proc/self"  # unwritable even for root
    rows = []
    for case, out in (("into an unwritable folder", f"{unwritable}/cam.yaml"),
                      ("--out an existing folder", tmp / "exports"),
                      ("--out its own input", results)):
        fmt = "json" if out == results else "opencv-fisheye"
        outcome = fisheye(["export", results, "--to", fmt, "--out", out])
        rows.append(row(f"6 export {case}", f"fisheye export --to {fmt}", outcome,
                        left_text(outcome, tmp)))
    return rows


def case_jobs(tmp):
    outcome = fisheye(["detect", image_config(tmp, tmp / "jobs", jobs=1000)])
    return [row("7 `jobs: 1000` on this machine", "fisheye detect", outcome,
                left_text(outcome, tmp / "jobs", f"{outcome.processes} processes at most"))]


def case_limits(tmp):
    rows = []
    obs = tmp / "two_million.csv"
    rng = np.random.default_rng(0)
    n = 2_000_000
    uv = rng.uniform(0, 2000, (n, 2))
    with open(obs, "w", encoding="utf-8") as handle:
        handle.write("image,id,u,v\n")
        np.savetxt(handle, np.column_stack([np.arange(n), uv]), fmt="img,%d,%.3f,%.3f")
    config = observation_config(tmp, tmp / "resection", memory_gb=4.0,
                                adjustment={"mode": "resection"})
    data = yaml.safe_load(config.read_text(encoding="utf-8"))
    data["input"]["observations"] = str(obs)
    write_yaml(config, data)
    outcome = fisheye(["adjust", config])
    rows.append(row("8 resection of 2,000,000 observations, memory_gb 4",
                    "fisheye adjust", outcome, left_text(outcome, tmp / "resection")))
    from tests.use.scenes import write_results
    from tests.use.test_export import NARROW

    results = write_results(tmp / "results.json", NARROW)
    outcome = fisheye(["rectify", results, SAMPLE / "images" / "img_00.jpg", "--view",
                       "perspective", "--size", "30000", "30000", "--memory-gb", "4",
                       "--out", tmp / "views"])
    rows.append(row("8 rectify --size 30000 30000, --memory-gb 4", "fisheye rectify", outcome,
                    left_text(outcome, tmp)))
    config = image_config(tmp, tmp / "huge", memory_gb=4.0,
                          camera={"width_px": 20000, "height_px": 20000,
                                  "pixel_size_mm": 0.002})
    outcome = fisheye(["detect", config])
    rows.append(row("8 detect 20000 x 20000 px images, memory_gb 4", "fisheye detect",
                    outcome, left_text(outcome, tmp / "huge")))
    from tests.test_limits import png_header

    stray = tmp / "stray"
    stray.mkdir()
    for name in ("img_00.jpg", "img_01.jpg"):
        shutil.copy(SAMPLE / "images" / name, stray / name)
    png_header(stray / "img_huge.png", 20000, 20000)
    outcome = fisheye(["detect", image_config(tmp, tmp / "stray_out", images=stray)])
    refused = next((line for line in outcome.stderr.splitlines() if "img_huge" in line), "-")
    outcome.stderr = refused
    rows.append(row("8 a stray 20000 x 20000 px image among 2 good ones", "fisheye detect",
                    outcome, left_text(outcome, tmp / "stray_out", "the 2 good images "
                                       "measured" if outcome.code == 0 else "")))
    return rows


def table(rows, header=("case", "command", "exit", "message (last stderr line)", "seconds",
                         "peak MB", "left behind")):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(map(str, r)) + " |" for r in rows])


def _write_block(folder, block, name):
    from pipeline import io

    io.write_observations(folder / f"{name}_obs.csv", block.observations)
    io.write_reference(folder / f"{name}_ref.csv", block.reference)
    camera = block.camera
    data = {"camera": {"width_px": camera.width_px, "height_px": camera.height_px,
                       "pixel_size_mm": camera.pixel_size_mm, "model": camera.model},
            "input": {"observations": str(folder / f"{name}_obs.csv"),
                      "reference": str(folder / f"{name}_ref.csv")},
            "adjustment": {"mode": "resection" if len(block.image_names) == 1 else "bundle",
                           "outlier_rejection": False},
            "output": {"dir": str(folder / name)}}
    return write_yaml(folder / f"{name}.yaml", data), len(block.observations)


def estimates_against_peaks(tmp):
    """Each estimate of pipeline/limits.py beside the measured peak of the same work."""
    import cv2

    from pipeline import limits
    from tests.blocks import (
        TRUTH_PARAMS,
        box_points,
        hall_block,
        make_block,
        room_block,
        room_exteriors,
    )

    base = limits.WORKER_BASE_BYTES
    rows = []
    for scale in (1, 2):
        folder = tmp / f"detect_x{scale}"
        (folder / "images").mkdir(parents=True)
        image = cv2.imread(str(SAMPLE / "images" / "img_03.jpg"))
        if scale != 1:
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        cv2.imwrite(str(folder / "images" / "img_03.png"), image)
        height, width = image.shape[:2]
        camera = {"width_px": width, "height_px": height, "pixel_size_mm": 0.012 / scale}
        config = image_config(folder, folder / "out", images=folder / "images", jobs=1,
                              camera=camera, targets={"dot_diameter_m": 0.03})
        outcome = fisheye(["detect", config])
        need = limits.DETECT_BYTES_PER_PX * width * height + base
        rows.append([f"detect one {width} x {height} px image", need / 2**20,
                     outcome.peak_mb, outcome.seconds, outcome.code])
    rng = np.random.default_rng(1)
    room = room_block(rng)
    one = make_block(rng, box_points(rng, 100_000, (4.0, 5.0, 3.0)), room_exteriors()[:1],
                     TRUTH_PARAMS, room.camera, 0.1, min_rays=1)
    for name, block in (("resection", one), ("bundle", hall_block(rng))):
        config, n = _write_block(tmp, block, name)
        outcome = fisheye(["adjust", config])
        need = limits.ADJUST_BYTES_PER_OBSERVATION * n + base
        rows.append([f"{name} of {n} observations ({len(block.image_names)} images)",
                     need / 2**20, outcome.peak_mb, outcome.seconds, outcome.code])
    from tests.use.scenes import write_results
    from tests.use.test_export import NARROW

    results = write_results(tmp / "narrow.json", NARROW)
    image = tmp / "narrow.png"
    cv2.imwrite(str(image), np.full((NARROW.height_px, NARROW.width_px, 3), 128, np.uint8))
    side = 6000
    outcome = fisheye(["rectify", results, image, "--view", "perspective", "--size", side, side,
                       "--out", tmp / "views"])
    need = limits.RECTIFY_BYTES_PER_PX * side * side + base
    rows.append([f"rectify a {side} x {side} px view", need / 2**20, outcome.peak_mb,
                 outcome.seconds, outcome.code])
    return [[what, f"{need:.0f}", f"{peak:.0f}", f"{seconds:.1f}", code]
            for what, need, peak, seconds, code in rows]


def largest_within(budgets_gb=(4, 16)):
    """What fits a budget by the estimates of pipeline/limits.py."""
    from pipeline import limits

    rows = []
    for gb in budgets_gb:
        free = gb * 2**30 - limits.WORKER_BASE_BYTES
        image_px = free / limits.DETECT_BYTES_PER_PX
        view_px = free / limits.RECTIFY_BYTES_PER_PX
        rows.append([f"{gb} GB", f"{image_px / 1e6:.0f} Mpx ({image_px ** 0.5:.0f} px square)",
                     f"{free / limits.ADJUST_BYTES_PER_OBSERVATION:,.0f}",
                     f"{min(view_px ** 0.5, 30000):.0f} px square"])
    return rows


def run_cases():
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_faults_") as base:
        base = Path(base)
        reference = base / "reference"
        assert fisheye(["run", image_config(base, reference)]).code == 0
        for case in (case_alias_bomb, case_huge_sensor, case_batch, case_kill,
                     case_failed_rerun, case_export, case_jobs, case_limits):
            folder = base / case.__name__
            folder.mkdir()
            args = (folder, reference) if case is case_kill else (folder,)
            rows += case(*args)
    return rows


def update_doc(text):
    doc = DOC.read_text(encoding="utf-8")
    head, rest = doc.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    DOC.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}", encoding="utf-8")


def main():
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_limits_") as tmp:
        peaks = estimates_against_peaks(Path(tmp))
    text = table(run_cases())
    text += ("\n\nEstimates (pipeline/limits.py) against the measured peak of the same work:"
             "\n\n" + table(peaks, ("work", "estimate MB", "peak MB", "seconds", "exit")))
    text += ("\n\nThe largest work within a budget (`memory_gb`), by those estimates; one "
             "detection worker:\n\n" + table(largest_within(), (
                 "budget", "image to detect", "observations", "rectified view")))
    text += (f"\n\n_{time.perf_counter() - start:.0f} s on {_machine()}; memory budget by "
             "default half the available memory; peak MB sums the resident memory of the "
             "process tree._")
    update_doc(text)
    return "## Faults and hostile inputs (docs/robustness.md)\n\n" + text


def _machine():
    import os

    from pipeline.parallel import available_memory, usable_cores

    memory = available_memory()
    mem = f", {memory / 2**30:.0f} GB available" if memory else ""
    return f"{usable_cores()} cores{mem} (load {os.getloadavg()[0]:.1f})"
