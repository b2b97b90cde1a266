"""A small rendered ChArUco block (pipeline.synth.charuco), rendered once per test process:
6 views of the default 12 x 9 board with the paper's equisolid lens on a 1125 x 750 px,
32 um sensor (the same lens geometry), two of them reaching the edge of the image circle."""

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from pipeline import io
from pipeline.camera import Camera
from pipeline.synth.charuco import write_charuco_block
from pipeline.synth.config import synth_config

SETTINGS = {"camera": {"width_px": 1125, "height_px": 750, "pixel_size_mm": 0.032},
            "charuco": {"views": 6, "max_incidence_deg": 70.0},
            "render": {"supersample": 4}}


@functools.lru_cache(maxsize=1)
def small_block():
    """(folder, SynthConfig) of the block; the folder is removed when the process exits."""
    folder = Path(tempfile.mkdtemp(prefix="charuco_block_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    cfg = synth_config(SETTINGS)
    write_charuco_block(cfg, folder)
    return folder, cfg


def truth_camera(folder):
    t = io.read_json(Path(folder) / "truth" / "camera.json")
    return Camera.from_parameters(t["model"], t["width_px"], t["height_px"], t["pixel_size_mm"],
                                  t["parameters"])


def truth_table(folder):
    """{(image, id): (uv (2,), incidence_deg)} of the truth corners."""
    t = io.read_observations(Path(folder) / "truth" / "observations.csv")
    return {(i, p): (uv, float(a)) for i, p, uv, a in
            zip(t.images, t.ids, t.uv_px, t.extra["incidence_deg"])}
