"""`fisheye detect`: a rerun measures only the images an earlier run did not finish."""

import shutil
from pathlib import Path

import yaml

from tests.cli.runner import fisheye

SAMPLE = Path(__file__).resolve().parents[2] / "sample_images"


def _config(folder, names):
    images = folder / "images"
    images.mkdir()
    for name in names:
        shutil.copy(SAMPLE / "images" / name, images / name)
    data = {"camera": {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012},
            "targets": {"dot_diameter_m": 0.03},
            "input": {"images": str(images), "reference": str(SAMPLE / "reference.csv")},
            "report": {"overlays": False}, "jobs": 1, "output": {"dir": str(folder / "out")}}
    path = folder / "config.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path, images


def test_rerun_keeps_finished_images_and_measures_new_ones(tmp_path):
    names = sorted(p.name for p in (SAMPLE / "images").glob("*.jpg"))[:2]
    config, images = _config(tmp_path, names[:1])
    first = fisheye("detect", config)
    assert first.returncode == 0, first.stderr
    kept = list((tmp_path / "out").glob(".cache/detect-*/images/*.json"))
    assert len(kept) == 1
    stamp = kept[0].stat().st_mtime_ns
    observations = (tmp_path / "out" / "observations.csv").read_text()

    # The same settings and images: nothing is measured again, the output is the same.
    again = fisheye("detect", config)
    assert again.returncode == 0, again.stderr
    assert kept[0].stat().st_mtime_ns == stamp
    assert (tmp_path / "out" / "observations.csv").read_text() == observations
    # A new image changes the key: a new archive, the old one left as it was.
    shutil.copy(SAMPLE / "images" / names[1], images / names[1])
    more = fisheye("detect", config)
    assert more.returncode == 0, more.stderr
    assert len(list((tmp_path / "out").glob(".cache/detect-*/images/*.json"))) == 3
