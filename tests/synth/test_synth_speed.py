import time
from pathlib import Path

import pytest

from pipeline.synth import build_scene, load_synth_config, render_image

CONFIG = Path(__file__).parents[2] / "configs" / "synth_full.yaml"


@pytest.mark.slow
def test_full_size_image_renders_within_a_minute():
    start = time.perf_counter()
    image = render_image(build_scene(load_synth_config(CONFIG)), 0)
    assert image.shape == (3000, 4500, 3)
    assert time.perf_counter() - start < 60.0
