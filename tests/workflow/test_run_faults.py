"""`fisheye run` under faults: a batch goes on past any one config, and a run folder's
calibration outputs are one unit that a failed rerun removes together."""

import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).parents[2]
SAMPLE = ROOT / "sample_images"


def fisheye(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=600)


def observations_config(path, out, compare=False, **adjustment):
    """The sample block from its true observations (no detection): a run of a few seconds."""
    data = {"camera": {"width_px": 3000, "height_px": 2000, "pixel_size_mm": 0.012},
            "input": {"observations": str(SAMPLE / "truth" / "observations.csv"),
                      "reference": str(SAMPLE / "reference.csv")},
            "adjustment": {"parameters": ["c", "x0", "y0", "A1", "A2"], **adjustment},
            "report": {"compare": compare, "overlays": False},
            "compare": {"models": ["equisolid"], "adjustments": ["resection"]},
            "output": {"dir": str(out)}}
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_batch_goes_on_when_an_output_dir_is_an_existing_file(tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("not a folder\n", encoding="utf-8")
    bad = observations_config(tmp_path / "bad.yaml", blocker)
    good = observations_config(tmp_path / "good.yaml", tmp_path / "good_out")
    proc = fisheye("run", str(bad), str(good))
    assert proc.returncode == 2
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == 1 and "is an existing file, not a folder" in errors[0]
    assert "bad.yaml" in errors[0] and "Traceback" not in proc.stderr
    assert "| failed |" in proc.stdout and "| ok |" in proc.stdout  # the summary table
    assert (tmp_path / "good_out" / "results.json").is_file()
    assert blocker.read_text(encoding="utf-8") == "not a folder\n"


def test_failed_rerun_removes_every_calibration_output_together(tmp_path):
    out = tmp_path / "out"
    first = fisheye("run", str(observations_config(tmp_path / "run.yaml", out, compare=True)))
    assert first.returncode == 0, first.stderr
    exported = fisheye("export", str(out / "results.json"), "--to", "json",
                       "--out", str(out / "camera.json"))
    assert exported.returncode == 0, exported.stderr
    calibration = ("results.json", "report.html", "comparison.csv", "comparison.md", "compare",
                   "camera.json")
    assert all((out / name).exists() for name in calibration)
    # Not converged: the same folder, one iteration allowed.
    rerun = fisheye("run", str(observations_config(tmp_path / "run.yaml", out, compare=True,
                                                   max_iterations=1)))
    assert rerun.returncode == 1, rerun.stdout + rerun.stderr
    assert [name for name in calibration if (out / name).exists()] == []
    assert (out / "run.log").is_file()


def test_bad_input_rerun_leaves_no_stale_outputs_either(tmp_path):
    out = tmp_path / "out"
    config = observations_config(tmp_path / "run.yaml", out)
    assert fisheye("run", str(config)).returncode == 0
    data = yaml.safe_load(config.read_text(encoding="utf-8"))
    data["input"]["reference"] = str(tmp_path / "missing.csv")
    config.write_text(yaml.safe_dump(data), encoding="utf-8")
    rerun = fisheye("run", str(config))
    assert rerun.returncode == 2 and "missing.csv" in rerun.stderr
    left = sorted(p.name for p in out.iterdir())
    assert left == ["config.effective.yaml", "run.log"], left


def test_outputs_a_config_reads_are_never_removed(tmp_path):
    from pipeline.workflow.outputs import remove_outputs

    for name in ("results.json", "points.csv", "report.html", "observations.csv"):
        (tmp_path / name).write_text("x", encoding="utf-8")
    remove_outputs(tmp_path, also=("observations.csv",),
                   keep=[str(tmp_path / "points.csv"), str(tmp_path / "observations.csv"), ""])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["observations.csv", "points.csv"]
