import json
from pathlib import Path

import pytest
import yaml

from pipeline.cli import main
from pipeline.synth import load_synth_config
from tests.synth.small import TINY


def test_fisheye_synth_writes_a_block(tmp_path, capsys):
    config = tmp_path / "synth.yaml"
    data = {**TINY, "stations": {"convergent": False}, "render": {"format": "tiff",
                                                                 "bit_depth": 16}}
    config.write_text(yaml.safe_dump(data))
    out = tmp_path / "block"
    assert main(["synth", str(config), "--out", str(out)]) == 0
    assert (out / "images" / "img_00.tif").is_file()
    assert not (out / "images" / "img_01.tif").exists()
    cam = json.loads((out / "truth" / "camera.json").read_text())
    assert list(cam["images"]) == ["img_00"]
    # the saved effective config re-renders the same block
    again = load_synth_config(out / "truth" / "synth.yaml")
    assert again.camera.width_px == 450 and again.render.format == "tiff"


def test_bad_synth_config_exits_2(tmp_path, capsys):
    config = tmp_path / "synth.yaml"
    config.write_text("camera:\n  modle: equisolid\n")
    assert main(["synth", str(config), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "camera.modle" in err and "model" in err


def test_committed_configs_load():
    for name in ("synth_default", "synth_full"):
        cfg = load_synth_config(Path(__file__).parents[2] / "configs" / f"{name}.yaml")
        assert cfg.camera.width_px * cfg.camera.pixel_size_mm == pytest.approx(36.0)
