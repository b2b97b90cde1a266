"""Strict config loading: nearest-key messages, types, ranges, paths relative to the file."""


import pytest

from pipeline import config
from pipeline.errors import ConfigError
from tests.cli.runner import fisheye


def write(tmp_path, text):
    path = tmp_path / "run.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_defaults_follow_the_spec(tmp_path):
    cfg = config.load(write(tmp_path, ""))
    assert cfg.camera.model == "equisolid"
    assert cfg.targets.dictionary == "DICT_4X4_250" and cfg.targets.dot_diameter_m == 0.020
    assert cfg.adjustment.parameters == ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2", "C1", "C2")
    assert (cfg.adjustment.interior, cfg.adjustment.datum) == ("common", "free")
    assert cfg.adjustment.sigma_px == 0.1 and cfg.adjustment.outlier_rejection is True


def test_misspelt_key_names_the_nearest(tmp_path):
    with pytest.raises(ConfigError, match=r"'camera\.modle'; did you mean 'model'"):
        config.load(write(tmp_path, "camera:\n  modle: equisolid\n"))
    with pytest.raises(ConfigError, match=r"'adjustmnt'; did you mean 'adjustment'"):
        config.load(write(tmp_path, "adjustmnt:\n  mode: bundle\n"))


@pytest.mark.parametrize("text, message", [
    ("camera:\n  width_px: 4500.5\n", "camera.width_px: expected an integer"),
    ("camera:\n  pixel_size_mm: -1\n", "camera.pixel_size_mm: -1.0 is below the minimum"),
    ("camera:\n  model: fisheye\n", "camera.model: 'fisheye' is not one of"),
    ("adjustment:\n  outlier_rejection: yes please\n", "expected true or false"),
    ("adjustment:\n  parameters: c\n", "adjustment.parameters: expected a list"),
    ("adjustment:\n  interior: per_imag\n", "did you mean 'per_image'"),
    ("camera: [1, 2]\n", "camera: expected a mapping"),
    ("- a\n- b\n", "top level must be a mapping"),
    ("camera:\n  model: [\n", "not valid YAML"),
])
def test_bad_values_name_the_key(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        config.load(write(tmp_path, text))


@pytest.mark.parametrize("word", ["off", "no", "'off'"])
def test_a_bare_off_is_the_word_not_a_boolean(tmp_path, word):
    # YAML 1.1 reads a bare off as false; docs and SPEC write `eccentricity: off`.
    cfg = config.load(write(tmp_path, f"targets:\n  eccentricity: {word}\n"))
    assert cfg.targets.eccentricity == "off"


def test_a_bare_on_for_a_word_key_is_still_refused(tmp_path):
    with pytest.raises(ConfigError, match="targets.eccentricity: expected a string, got True"):
        config.load(write(tmp_path, "targets:\n  eccentricity: on\n"))


def test_relative_paths_resolve_against_the_config_file(tmp_path):
    cfg = config.load(write(tmp_path, "input:\n  images: imgs\n  reference: /abs/ref.csv\n"))
    assert cfg.input.images == str(tmp_path / "imgs")
    assert cfg.input.reference == "/abs/ref.csv"
    assert cfg.output.dir == str(tmp_path / "out")


def test_effective_config_round_trips(tmp_path):
    cfg = config.load(write(tmp_path, "adjustment:\n  parameters: [c, x0, y0]\n"))
    saved = tmp_path / "effective.yaml"
    config.dump(cfg, saved)
    assert config.load(saved) == cfg


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        config.load(tmp_path / "absent.yaml")


def test_cli_exits_2_with_a_one_line_message(tmp_path):
    path = write(tmp_path, "camera:\n  modle: equisolid\n")
    proc = fisheye("adjust", path, cwd=None)
    assert proc.returncode == 2
    assert "did you mean 'model'" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_template_lists_every_key_and_is_current():
    from pathlib import Path

    from pipeline.config_template import template

    path = Path(__file__).parents[2] / "configs" / "template.yaml"
    assert path.read_text(encoding="utf-8") == template(), (
        "configs/template.yaml is stale: run `python -m pipeline.config_template > "
        "configs/template.yaml`")
    assert config.load(path) == config.build(config.RunConfig, {}, "", path.parent)


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_non_finite_numbers_are_refused(tmp_path, value):
    with pytest.raises(ConfigError, match="adjustment.sigma_px: expected a finite number"):
        config.load(write(tmp_path, f"adjustment:\n  sigma_px: {value}\n"))
