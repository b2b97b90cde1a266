"""`fisheye adjust CONFIG`: csv files in, results.json and the effective config out."""

import json

import numpy as np

from pipeline import io
from pipeline.cli import main
from tests.blocks import room_block


def write_inputs(tmp_path, block, extra=""):
    io.write_observations(tmp_path / "observations.csv", block.observations)
    io.write_reference(tmp_path / "reference.csv", block.reference)
    config = tmp_path / "config.yaml"
    config.write_text("camera: {model: equisolid, c_mm: 8.0}\n"
                      "input: {observations: observations.csv, reference: reference.csv}\n"
                      f"output: {{dir: out}}\n{extra}", encoding="utf-8")
    return config


def test_adjust_writes_results_and_effective_config(tmp_path, capsys):
    block = room_block(np.random.default_rng(0), noise_px=0.1)
    config = write_inputs(tmp_path, block)
    assert main(["adjust", str(config)]) == 0
    out = json.loads((tmp_path / "out" / "results.json").read_text())
    spec = {"model", "mode", "interior_mode", "converged", "iterations", "sigma0_px",
            "n_observations", "n_unknowns", "redundancy", "interior", "images", "points",
            "object_precision_rms_mm", "correlations", "outliers", "check_points"}
    assert spec <= set(out) and set(out["interior"]) == {"common", "per_image"}
    assert out["converged"] and out["mode"] == "bundle"
    assert 0.09 < out["sigma0_px"] < 0.11
    # targets.eccentricity: auto corrected the observations of the bundle (20 mm discs).
    assert out["eccentricity"]["n"] > 0.9 * out["n_image_points"]
    assert (tmp_path / "out" / "config.effective.yaml").exists()
    assert "sigma0" in capsys.readouterr().out
    assert main(["adjust", str(config), "--out", str(tmp_path / "other")]) == 0
    assert (tmp_path / "other" / "results.json").exists()


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    block = room_block(np.random.default_rng(0))
    config = write_inputs(tmp_path, block, "adjustment: {mode: resection}\n")
    assert main(["adjust", str(config)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "mode resection needs the observations of one" in err
    assert not (tmp_path / "out" / "results.json").exists()


def test_missing_input_key_exits_2(tmp_path, capsys):
    config = tmp_path / "config.yaml"
    config.write_text("input: {reference: r.csv}\n", encoding="utf-8")
    assert main(["adjust", str(config)]) == 2
    assert "input.observations is not set" in capsys.readouterr().err


def test_not_converged_exits_1_without_results(tmp_path, capsys):
    block = room_block(np.random.default_rng(0), noise_px=0.1)
    config = write_inputs(tmp_path, block, "adjustment: {max_iterations: 1}\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "results.json").write_text("{}")  # stale, from an earlier run
    assert main(["adjust", str(config)]) == 1
    assert "max_iterations" in capsys.readouterr().err
    assert not (tmp_path / "out" / "results.json").exists()


def test_points_csv_is_the_results_points_as_a_reference_csv(tmp_path):
    block = room_block(np.random.default_rng(0), noise_px=0.1)
    config = write_inputs(tmp_path, block)
    assert main(["adjust", str(config)]) == 0
    out = json.loads((tmp_path / "out" / "results.json").read_text())
    assert "\n" not in (tmp_path / "out" / "results.json").read_text().strip()  # compact
    points = io.read_reference(tmp_path / "out" / "points.csv")
    assert points.ids == tuple(out["points"])
    for axis, k in zip("XYZ", range(3)):
        np.testing.assert_array_equal(points.xyz_m[:, k],
                                      [p[axis]["value"] for p in out["points"].values()])
        np.testing.assert_array_equal(points.sigma_m[:, k],
                                      [p[axis]["std"] for p in out["points"].values()])
    assert points.roles == tuple(p["role"] for p in out["points"].values())
    assert (points.sigma_m > 0).all()  # a free network: every point estimated
