"""Worker counts and size limits: `jobs: 1000` starts no more processes than cores, and work
too large for the memory budget is refused up front with its estimate and the key to change."""

import os
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest
import yaml

from pipeline import limits
from pipeline.errors import InputError
from pipeline.parallel import map_items, usable_cores, worker_count

ROOT = Path(__file__).parents[1]
SAMPLE = ROOT / "sample_images"


def worker_pid(_):
    return os.getpid()


def test_jobs_1000_starts_no_more_processes_than_cores():
    pids = {pid for _, pid in map_items(worker_pid, range(4 * usable_cores() + 4), jobs=1000)}
    assert 1 <= len(pids) <= usable_cores()
    assert worker_count(1000, 50) == min(usable_cores(), 50)


def test_worker_count_fits_the_memory_budget():
    gb = 2**30
    # 2.5 GB for workers that each need 0.2 GB of their own plus 1 GB per image: 2 fit.
    assert worker_count(8, 50, memory_per_item=gb, budget=2.5 * gb) == min(2, usable_cores())
    assert worker_count(8, 50, memory_per_item=100 * gb, budget=2.5 * gb) == 1


def png_header(path, width, height):
    """A PNG that declares width x height but holds one compressed row: its header alone says
    how large decoding it would be."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                     + chunk(b"IDAT", zlib.compress(b"\x00" * (width + 1))) + chunk(b"IEND", b""))
    return path


def test_a_huge_stray_image_is_refused_from_its_header(tmp_path):
    from pipeline.config import CameraConfig

    image = png_header(tmp_path / "huge.png", 20000, 20000)
    with pytest.raises(InputError, match="huge is 20000 x 20000 px but camera"):
        limits.check_image_header(image, CameraConfig(width_px=3000, height_px=2000))


def fisheye(*args):
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    return proc, time.perf_counter() - start


def config(tmp_path, **top):
    data = {"camera": {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012},
            "input": {"images": str(SAMPLE / "images"),
                      "observations": str(SAMPLE / "truth" / "observations.csv"),
                      "reference": str(SAMPLE / "reference.csv")},
            "adjustment": {"mode": "bundle"}, "output": {"dir": str(tmp_path / "out")}, **top}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _refused(proc, seconds, *words):
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and "needs about" in line and "GB" in line
    assert all(w in line for w in words), line
    assert seconds < 60  # refused up front, not after the work


def test_detection_of_images_too_large_for_the_budget_is_refused(tmp_path):
    path = config(tmp_path, memory_gb=4.0,
                  camera={"width_px": 20000, "height_px": 20000, "pixel_size_mm": 0.002})
    _refused(*fisheye("detect", str(path)), "20000 x 20000", "memory_gb")


def test_two_million_observations_exceed_4_gb_and_a_tenth_of_that_does_not():
    with pytest.raises(InputError, match="2000000 observations needs about 7.6 GB"):
        limits.check_adjustment(2_000_000, memory_gb=4.0)
    limits.check_adjustment(200_000, memory_gb=4.0)


def test_adjust_command_applies_the_budget_before_adjusting(tmp_path):
    path = config(tmp_path, memory_gb=0.1)  # below a process's own footprint
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    data["input"].pop("images")
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    _refused(*fisheye("adjust", str(path)), "observations", "memory_gb")
    assert not (tmp_path / "out" / "results.json").exists()


def test_a_view_too_large_for_the_budget_is_refused(tmp_path):
    results = tmp_path / "results.json"
    from tests.use.scenes import write_results
    from tests.use.test_export import NARROW

    write_results(results, NARROW)
    image = tmp_path / "img.png"
    image.write_bytes(b"")  # never read: the view is refused first
    proc, seconds = fisheye("rectify", str(results), str(image), "--view", "perspective",
                            "--size", "30000", "30000", "--memory-gb", "4")
    _refused(proc, seconds, "30000 x 30000", "--size")


def test_observation_rows_are_estimated_before_reading(tmp_path):
    path = tmp_path / "observations.csv"
    rows = [f"img_{i % 7},{i},{1000 + i * 0.123:.3f},{500 + i * 0.456:.3f}" for i in range(20000)]
    path.write_text("image,id,u,v\n" + "\n".join(rows) + "\n", encoding="utf-8")
    assert abs(limits.estimated_rows(path) - 20000) < 2000  # rows lengthen with the ids
    with pytest.raises(InputError, match=r"observations \(estimated from observations.csv\)"):
        limits.check_observation_file(path, memory_gb=0.1)
