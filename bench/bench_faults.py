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
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from bench.faults_harness import (
    SAMPLE,
    fisheye,
    image_config,
    left_text,
    observation_config,
    row,
    stale,
    table,
    write_yaml,
)
from bench.faults_limits import estimates_against_peaks, largest_within

ROOT = Path(__file__).parents[1]
DOC = ROOT / "docs" / "robustness.md"
README = ROOT / "README.md"
LIMITS_COLUMNS = ("budget", "image to detect", "observations", "rectified view")
BEGIN, END = "<!-- bench_faults: begin (generated) -->", "<!-- bench_faults: end -->"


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


def update_block(path, text, begin=BEGIN, end=END):
    """Replace the generated block between the markers of a markdown file."""
    doc = path.read_text(encoding="utf-8")
    head, rest = doc.split(begin, 1)
    tail = rest.split(end, 1)[1]
    path.write_text(f"{head}{begin}\n{text}\n{end}{tail}", encoding="utf-8")


def main():
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_limits_") as tmp:
        peaks = estimates_against_peaks(Path(tmp))
    text = table(run_cases())
    text += ("\n\nEstimates (pipeline/limits.py) against the measured peak of the same work:"
             "\n\n" + table(peaks, ("work", "estimate MB", "peak MB", "seconds", "exit")))
    text += ("\n\nThe largest work within a budget (`memory_gb`), by those estimates; one "
             "detection worker:\n\n" + table(largest_within(), LIMITS_COLUMNS))
    text += (f"\n\n_{time.perf_counter() - start:.0f} s on {_machine()}; memory budget by "
             "default half the available memory; peak MB sums the resident memory of the "
             "process tree._")
    update_block(DOC, text)
    update_block(README, table(largest_within(), LIMITS_COLUMNS),
                 "<!-- limits: begin (generated) -->", "<!-- limits: end -->")
    return "## Faults and hostile inputs (docs/robustness.md)\n\n" + text


def _machine():
    import os

    from pipeline.parallel import available_memory, usable_cores

    memory = available_memory()
    mem = f", {memory / 2**30:.0f} GB available" if memory else ""
    return f"{usable_cores()} cores{mem} (load {os.getloadavg()[0]:.1f})"
