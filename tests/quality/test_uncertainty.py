"""Projection uncertainty: first-order prediction against a Monte Carlo over noise seeds, the
covariance kept in results.json, the CSV and the command line."""

import csv

import numpy as np
import pytest

from bench.uncertainty_mc import monte_carlo
from pipeline import io
from pipeline import results as results_file
from pipeline.cli import main as cli_main
from pipeline.quality.uncertainty import uncertainty_map


@pytest.mark.parametrize("model, field_deg, distance_m", [("stereographic", 190, None),
                                                         ("equisolid", 180, 2.0)])
def test_monte_carlo_spread_matches_prediction(model, field_deg, distance_m):
    # 24 fixed seeds of a small block: a 24-sample std scatters by ~15 %, so 0.7-1.4 is
    # ~2.5 sigma; the bench runs the 50-seed check of the issue (bench/results.md).
    mc = monte_carlo(model, field_deg, seeds=24, n=9, n_points=90, distance_m=distance_m)
    assert len(mc.ratio) > 20 and mc.incidence_deg.max() > 70
    assert 0.7 < mc.ratio.min() and mc.ratio.max() < 1.4


def test_covariance_kept_in_results(run_dir):
    results = io.read_json(run_dir / "results.json")
    cov = results["covariance"]
    names = cov["parameters"]
    assert names == ["c", "x0", "y0", "A1", "A2", "A3", "B1", "B2", "C1", "C2"]
    matrix = np.array(cov["matrix"])
    assert matrix.shape == (16, 16) and np.allclose(matrix, matrix.T)
    # Its camera block gives the parameter stds results.json reports.
    for i, name in enumerate(names):
        assert np.sqrt(matrix[6 + i, 6 + i]) == pytest.approx(
            results["interior"]["common"][name]["std"], rel=1e-6)


def test_distance_case_tends_to_rotation_only(run_dir):
    results = results_file.read(run_dir / "results.json")
    near = uncertainty_map(results, 15, distance_m=1.0)
    far = uncertainty_map(results, 15, distance_m=1e6)
    far2 = uncertainty_map(results, 15, distance_m=1e7)
    # Translations stop counting far away; the result converges (to camera + mean rotation).
    assert np.allclose(far.std_px, far2.std_px, rtol=1e-4)
    assert not np.allclose(near.std_px, far.std_px, rtol=1e-2)


def test_command_writes_csv_and_map(run_dir, tmp_path, capsys):
    assert cli_main(["uncertainty", str(run_dir / "results.json"), "--out", str(tmp_path),
                     "--grid", "20"]) == 0
    with open(tmp_path / "uncertainty.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["u", "v", "std_px", "std_u_px", "std_v_px"]
    values = np.array(rows[1:], float)
    assert len(values) > 100 and np.isfinite(values).all()
    assert np.allclose(values[:, 2] ** 2, values[:, 3] ** 2 + values[:, 4] ** 2)
    assert (tmp_path / "uncertainty.png").stat().st_size > 10000
    assert "projection std median" in capsys.readouterr().out


@pytest.mark.parametrize("extra, message", [
    (["--distance", "-1"], "--distance"),
    (["--grid", "1"], "--grid"),
])
def test_bad_options_exit_2(run_dir, tmp_path, capsys, extra, message):
    assert cli_main(["uncertainty", str(run_dir / "results.json"), "--out", str(tmp_path),
                     *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_results_without_covariance_exit_2(run_dir, tmp_path, capsys):
    results = io.read_json(run_dir / "results.json")
    del results["covariance"]
    io.write_json(tmp_path / "old.json", results)
    assert cli_main(["uncertainty", str(tmp_path / "old.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert "covariance" in err and "rerun" in err and len(err.splitlines()) == 1


def test_not_json_exit_2(tmp_path, capsys):
    (tmp_path / "x.json").write_text("{", encoding="utf-8")
    assert cli_main(["uncertainty", str(tmp_path / "x.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err
