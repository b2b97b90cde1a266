"""`fisheye run` / `fisheye adjust` without input.reference: outputs, scale keys, bad input."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline import io
from tests.blocks import room_block

ROOT = Path(__file__).parents[2]


def fisheye(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("unsurveyed_run")
    block = room_block(np.random.default_rng(2), noise_px=0.1)
    io.write_observations(folder / "observations.csv", block.observations)
    return folder, block


def config(folder, name, **input_keys):
    data = {"camera": {"model": "equisolid", "c_mm": 9.6},
            "input": {"observations": "observations.csv", **input_keys},
            "output": {"dir": name}}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_run_without_reference_writes_points_and_arbitrary_scale(inputs):
    folder, block = inputs
    proc = fisheye("run", str(config(folder, "free")))
    assert proc.returncode == 0, proc.stderr
    res = io.read_json(folder / "free" / "results.json")
    assert res["scale"] == "arbitrary" and res["converged"] and "bootstrap" in res
    points = io.read_reference(folder / "free" / "points.csv")
    assert set(points.ids) == set(block.reference.ids) and set(points.roles) == {"tie"}
    assert (folder / "free" / "report.html").stat().st_size > 10000
    # The eccentricity correction needs the targets' size in the block's unit: not without
    # distances.
    assert "eccentricity" not in res
    assert any("eccentricity not corrected" in w for w in res["warnings"])


def test_adjust_with_a_tape_corrects_eccentricity_in_metres(inputs):
    folder, block = inputs
    index = block.reference.index()
    a, b = block.reference.xyz_m[index["P1"]], block.reference.xyz_m[index["P2"]]
    tape = float(np.linalg.norm(a - b))
    (folder / "tape.csv").write_text(f"id1,id2,distance_m\nP1,P2,{tape!r}\n", encoding="utf-8")
    proc = fisheye("adjust", str(config(folder, "taped", distances="tape.csv")))
    assert proc.returncode == 0, proc.stderr
    res = io.read_json(folder / "taped" / "results.json")
    assert res["scale"] == "distances" and res["eccentricity"]["n"] > 0
    assert res["scale_factor"]["value"] == pytest.approx(1.0, abs=1e-3)  # adjusted in metres


@pytest.mark.parametrize("body, message", [
    ("id1,id2,distance_m\nP1,P404,2.0\n", "distances.csv:2: id 'P404' is not a target"),
    ("id1,id2,distance_m\nP1,P2,-2.0\n", "distances.csv:2: distance_m must be positive"),
    ("id1,id2,distance_m,sd_m\nP1,P2,2.0,0\n", "distances.csv:2: standard deviation sd_m"),
])
def test_bad_distances_exit_2_with_one_line(inputs, body, message):
    folder, _ = inputs
    (folder / "distances.csv").write_text(body, encoding="utf-8")
    for command in ("run", "adjust"):
        proc = fisheye(command, str(config(folder, "bad", distances="distances.csv")))
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert message in lines[-1] and "Traceback" not in proc.stderr


def test_one_image_exits_2(inputs):
    folder, block = inputs
    one = block.observations.subset(np.array(block.observations.images) == "img03")
    io.write_observations(folder / "one.csv", one)
    proc = fisheye("adjust", str(config(folder, "one", observations="one.csv")))
    assert proc.returncode == 2
    assert "at least two images sharing targets" in proc.stderr
