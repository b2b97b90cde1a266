"""A `fisheye run` killed during detection (SIGTERM or SIGKILL) leaves no process and no
temporary file behind, and its rerun resumes from the images already measured, ending with
the same outputs as a run that was never interrupted."""

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bench.processes import descendants, running, wait_for

ROOT = Path(__file__).parents[2]
SAMPLE = ROOT / "sample_images"
N_IMAGES = 4
DEADLINE_S = 300  # generous: a loaded 2-core machine


def write_config(folder, out):
    images = folder / "images"
    images.mkdir(exist_ok=True)
    for path in sorted((SAMPLE / "images").glob("*.jpg"))[:N_IMAGES]:
        shutil.copy(path, images / path.name)
    data = {"camera": {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012},
            "targets": {"dot_diameter_m": 0.03},
            "input": {"images": str(images), "reference": str(SAMPLE / "reference.csv")},
            "adjustment": {"parameters": ["c", "x0", "y0", "A1", "A2"]},
            "report": {"compare": False, "overlays": False}, "jobs": 2,
            "output": {"dir": str(out)}}
    path = folder / f"{out.name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def fisheye_run(config):
    return subprocess.run([sys.executable, "-m", "pipeline", "run", str(config)],
                          capture_output=True, text=True, timeout=DEADLINE_S)


def archived(out):
    return list(out.glob(".cache/detect-*/images/*.json"))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uninterrupted")
    out = folder / "out"
    proc = fisheye_run(write_config(folder, out))
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="process tree from /proc")
@pytest.mark.parametrize("signum", [pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                    signal.SIGKILL], ids=["term", "kill"])
def test_killed_run_leaves_nothing_and_resumes(tmp_path, uninterrupted, signum):
    out = tmp_path / "out"
    config = write_config(tmp_path, out)
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "run", str(config)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        # Part way: some images measured, the rest still running in the workers.
        assert wait_for(lambda: archived(out) or proc.poll() is not None, DEADLINE_S)
        assert proc.poll() is None, "the run finished before it could be killed"
        workers = descendants(proc.pid)
        assert len(workers) >= 2, workers  # forkserver, workers, resource tracker
        done_before = len(archived(out))
        assert done_before < N_IMAGES
        os.kill(proc.pid, signum)
        proc.wait(timeout=DEADLINE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    expected = -signal.SIGKILL if signum == signal.SIGKILL else 128 + signal.SIGTERM
    assert proc.returncode == expected, proc.stderr.read()
    alive = wait_for(lambda: not [p for p in workers if running(p)], timeout=60)
    assert alive, [Path(f"/proc/{p}/cmdline").read_text() for p in workers if running(p)]
    assert [p.name for p in out.rglob("*") if ".tmp-" in p.name] == []
    assert not (out / "results.json").exists()

    rerun = fisheye_run(config)
    assert rerun.returncode == 0, rerun.stderr
    log = (out / "run.log").read_text(encoding="utf-8")
    resumed = re.search(r"detection: (\d+) of \d+ images resumed", log)
    assert resumed and int(resumed.group(1)) >= done_before, log
    for name in ("observations.csv", "results.json"):
        assert (out / name).read_bytes() == (uninterrupted / name).read_bytes(), name
