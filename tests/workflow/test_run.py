"""`fisheye run` end to end on the committed sample block, as `make demo` runs it.

Checks the paper's qualitative outcome (Tables 1, 3, 4) on the default synthetic block, the
truth inside the estimates' confidence, the cache, and batch behaviour with a bad config.
"""

import csv
import json
from pathlib import Path

import pytest
import yaml

from tests.cli.runner import fisheye

ROOT = Path(__file__).parents[2]
SAMPLE = ROOT / "sample_images"
SPEC_KEYS = {"model", "mode", "interior_mode", "converged", "iterations", "sigma0_px",
             "n_observations", "n_unknowns", "redundancy", "interior", "images", "points",
             "object_precision_rms_mm", "correlations", "outliers", "check_points"}


def write_config(folder, **changes):
    data = yaml.safe_load((ROOT / "configs" / "sample_block.yaml").read_text(encoding="utf-8"))
    data["input"] = {k: str((ROOT / "configs" / v).resolve()) for k, v in data["input"].items()}
    data["output"] = {"dir": str(folder / "out")}
    for section, values in changes.items():
        data.setdefault(section, {}).update(values)
    path = folder / "run.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sample_run")
    config = write_config(folder)
    proc = fisheye("run", str(config))
    assert proc.returncode == 0, proc.stderr
    return folder / "out", proc, config


def comparison(out):
    with open(out / "comparison.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return {(r["adjustment"], r["model"], r["parameter_set"]): r for r in rows}


def sigma0(rows, adjustment, model, pset):
    row = rows[(adjustment, model, pset)]
    assert row["converged"] == "True", (adjustment, model, pset)
    return float(row["sigma0_px"])


def test_run_writes_every_output(sample_run):
    out, proc, _ = sample_run
    for name in ("observations.csv", "results.json", "report.html", "config.effective.yaml",
                 "run.log", "comparison.csv", "comparison.md"):
        assert (out / name).is_file(), name
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert SPEC_KEYS <= set(results)
    assert results["converged"] and len(results["images"]) == 10
    assert "report.html" in proc.stdout and "Spatial resection" in proc.stdout
    # targets.eccentricity: auto (the default) corrected every observation of the bundle.
    ecc = results["eccentricity"]
    assert ecc["n"] >= 0.95 * results["n_image_points"] and 0.005 < ecc["rms_px"] < ecc["max_px"]
    assert "eccentricity correction" in (out / "report.html").read_text(encoding="utf-8")


def test_comparison_and_report_carry_projection_differences(sample_run):
    # Before the rerun test below, which rewrites report.html without the comparison.
    out = sample_run[0]
    rows = comparison(out)
    best = {r["diff_to"] for r in rows.values() if r["diff_to"]}
    assert best, "no projection difference in comparison.csv"
    for row in rows.values():
        if row["diff_to"] and row["model"] == row["diff_to"]:
            assert float(row["diff_rms_px"]) == 0.0
        elif row["diff_to"]:
            assert float(row["diff_max_px"]) >= float(row["diff_rms_px"]) > 0.0
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "Projection uncertainty" in text and "Projection difference" in text


def test_comparison_sees_the_runs_corrected_observations(sample_run):
    """The comparison's bundle of the configured model and parameters is the run's own
    adjustment: the same observations, eccentricity-corrected, less the same outliers."""
    out = sample_run[0]
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["eccentricity"]["n"] > 0
    same = sigma0(comparison(out), "bundle", "equisolid", "+C")
    assert abs(same - results["sigma0_px"]) < 1e-4 * results["sigma0_px"]


def test_paper_pattern_of_the_model_comparison(sample_run):
    rows = comparison(sample_run[0])
    assert len(rows) == 3 * 5 * 4
    fisheyes = ("equidistant", "orthographic", "stereographic", "perspective")
    for adjustment in ("resection", "bundle"):
        io_best = sigma0(rows, adjustment, "equisolid", "io")
        # Without additional parameters the true projection is by far the best.
        assert all(sigma0(rows, adjustment, m, "io") > 3 * io_best for m in fisheyes)
        with_a = {m: sigma0(rows, adjustment, m, "+A") for m in ("equidistant", "equisolid")}
        full = sigma0(rows, adjustment, "equisolid", "+C")
        # With A1-A3 equidistant and equisolid come close to the noise level of the full
        # true model (equidistant keeps a few hundredths of a pixel of radial misfit) ...
        assert full <= with_a["equisolid"] < 1.6 * full
        assert with_a["equidistant"] < 2.5 * full
        # ... stereographic improves by orders of magnitude, orthographic and perspective
        # stay far worse.
        stereo = sigma0(rows, adjustment, "stereographic", "+A")
        assert stereo < 0.05 * sigma0(rows, adjustment, "stereographic", "io")
        assert sigma0(rows, adjustment, "orthographic", "+A") > 10 * with_a["equisolid"]
        assert sigma0(rows, adjustment, "perspective", "+A") > 50 * with_a["equisolid"]


def test_truth_lies_within_three_std_of_the_true_model(sample_run):
    out = sample_run[0]
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    truth = json.loads((SAMPLE / "truth" / "camera.json").read_text(encoding="utf-8"))
    for name, entry in results["interior"]["common"].items():
        assert entry["std"] > 0
        assert abs(entry["value"] - truth["parameters"][name]) < 3 * entry["std"], name
    assert "Estimates against the synthetic truth" in (out / "report.html").read_text("utf-8")


def test_rerun_with_new_adjustment_settings_reuses_detection(sample_run, tmp_path):
    out, _, config = sample_run
    data = yaml.safe_load(config.read_text(encoding="utf-8"))
    data["adjustment"]["parameters"] = ["c", "x0", "y0", "A1", "A2", "A3"]
    data["report"]["compare"] = False
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump(data), encoding="utf-8")
    proc = fisheye("run", str(changed))
    assert proc.returncode == 0, proc.stderr
    assert "detection cached" in (out / "run.log").read_text(encoding="utf-8")
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["interior"]["common"]["B1"]["std"] == 0


def test_batch_goes_on_after_a_bad_config(sample_run, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera:\n  modle: equisolid\n", encoding="utf-8")
    good = tmp_path / "good.yaml"
    data = yaml.safe_load(sample_run[2].read_text(encoding="utf-8"))
    data["report"] = {"compare": False}
    data["output"] = {"dir": str(tmp_path / "good_out")}
    data["input"] = {"observations": str(sample_run[0] / "observations.csv"),
                     "reference": data["input"]["reference"]}
    good.write_text(yaml.safe_dump(data), encoding="utf-8")
    proc = fisheye("run", str(bad), str(good))
    assert proc.returncode == 2
    assert "did you mean 'model'" in proc.stderr
    assert "| ok |" in proc.stdout and "| failed |" in proc.stdout
    assert (tmp_path / "good_out" / "results.json").is_file()


def test_failed_adjustment_writes_no_results(tmp_path):
    reference = tmp_path / "reference.csv"
    reference.write_text("id,X,Y,Z\n1,0,0,3\n2,1,0,3\n", encoding="utf-8")
    observations = tmp_path / "observations.csv"
    observations.write_text("image,id,u,v\na,1,1500,1000\na,2,1800,1000\n", encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("{}", encoding="utf-8")  # stale, from an earlier run
    config = tmp_path / "run.yaml"
    config.write_text(f"camera: {{width_px: 3000, height_px: 2000, pixel_size_mm: 0.012}}\n"
                      f"input: {{observations: {observations}, reference: {reference}}}\n"
                      f"output: {{dir: {out}}}\n", encoding="utf-8")
    proc = fisheye("run", str(config))
    assert proc.returncode in (1, 2)
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not (out / "results.json").exists()
    assert (out / "observations.csv").exists()

