"""`fisheye run` with targets.charuco and no reference on a rendered board (docs/charuco.md)."""

import numpy as np
import pytest

from bench.peers.accuracy import grid_error, truth_lens
from pipeline import io
from pipeline import results as results_file
from pipeline.workflow.run import run_config
from tests.charuco_block import small_block, truth_camera, truth_table


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder, _ = small_block()
    out = tmp_path_factory.mktemp("charuco_run")
    summary = run_config(folder / "config.yaml", out=out)
    assert summary.status == "ok", summary.message
    return out


def test_run_calibrates_from_the_board_alone(run_dir):
    tmp_path = run_dir
    folder, _ = small_block()
    results = results_file.read(tmp_path / "results.json")
    truth = truth_camera(folder)
    assert results.converged and results.datum == "control"
    for name, estimate in results.interior_common.items():  # every parameter within 3 std
        assert abs(estimate.value - truth.parameter_dict()[name]) < 3 * estimate.std, name
    assert 0.5 < results.variance_factor < 2.0  # the corners' su, sv are honest
    grid = grid_error(truth_lens(results.camera_model()), truth, 85.0)
    assert grid.rms_px < 0.1 and grid.n_failed == 0
    obs = io.read_observations(tmp_path / "observations.csv")
    table = truth_table(folder)
    err = np.array([obs.uv_px[k] - table[key][0]
                    for k, key in enumerate(zip(obs.images, obs.ids))])  # no id off the truth
    assert np.abs(err).max() < 0.5
    assert obs.extra["kind"].count("charuco_model") >= 50  # re-found through the model
    # the board frame is the object frame: the camera centres are the truth's
    poses = io.read_json(folder / "truth" / "camera.json")["images"]
    for name, pose in poses.items():
        centre = [results.images[name][k].value for k in ("X0", "Y0", "Z0")]
        assert np.allclose(centre, [pose[k] for k in ("X0", "Y0", "Z0")], atol=2e-3)


def test_adjust_from_charuco_observations_uses_the_board(run_dir, tmp_path):
    import argparse

    import yaml

    from pipeline.commands import adjust

    folder, _ = small_block()
    data = yaml.safe_load((folder / "config.yaml").read_text())
    data["input"] = {"observations": str(run_dir / "observations.csv")}
    path = tmp_path / "adjust.yaml"
    path.write_text(yaml.safe_dump(data))
    assert adjust.main(argparse.Namespace(config=str(path), out=str(tmp_path / "adj"))) == 0
    again = results_file.read(tmp_path / "adj" / "results.json")
    first = results_file.read(run_dir / "results.json")
    assert again.datum == "control"
    assert abs(again.interior_common["c"].value - first.interior_common["c"].value) < 1e-6
