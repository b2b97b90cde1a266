"""`fisheye synth` without a survey: the run config names no reference, the truth keeps it,
taped distances are exact; and the block calibrates from its coded targets and one tape."""

import numpy as np
import pytest
import yaml

from pipeline import io
from pipeline.adjust import adjust
from pipeline.cli import main
from pipeline.config import load
from pipeline.orient.geometry import similarity_transform
from pipeline.synth import build_scene, synth_config
from pipeline.synth.block import write_truth
from pipeline.synth.config import PAPER_LENS


@pytest.fixture(scope="module")
def unsurveyed_block(tmp_path_factory):
    out = tmp_path_factory.mktemp("unsurveyed")
    # Every target coded, so that the observation-level run below needs no matching.
    cfg = synth_config({"layout": {"coded_max_incidence_deg": 90.0},
                        "survey": {"reference": False, "distances": 2}})
    scene = build_scene(cfg)
    write_truth(scene, out)
    return out, scene


def test_block_withholds_the_reference_and_tapes_coded_targets(unsurveyed_block):
    out, scene = unsurveyed_block
    run = yaml.safe_load((out / "config.yaml").read_text(encoding="utf-8"))
    assert "reference" not in run["input"] and run["input"]["distances"] == "distances.csv"
    assert not (out / "reference.csv").exists()
    truth = io.read_reference(out / "truth" / "reference.csv")
    tapes = io.read_distances(out / "distances.csv")
    assert len(tapes) == 2 and len(set(tapes.id1 + tapes.id2)) == 4
    index, t = truth.index(), scene.targets
    for a, b, d in zip(tapes.id1, tapes.id2, tapes.distance_m):
        assert d == pytest.approx(np.linalg.norm(truth.xyz_m[index[a]] - truth.xyz_m[index[b]]),
                                  abs=1e-12)
        assert t.face[index[a]] == t.face[index[b]] and t.coded[[index[a], index[b]]].all()
    assert tapes.distance_m[0] >= tapes.distance_m[1] > 2.0


def test_the_block_calibrates_from_coded_targets_and_tapes(unsurveyed_block, tmp_path):
    out, _ = unsurveyed_block
    truth_obs = io.read_observations(out / "truth" / "observations.csv")
    rng = np.random.default_rng(0)
    noisy = io.Observations(truth_obs.images, truth_obs.ids,
                            truth_obs.uv_px + rng.normal(0, 0.05, truth_obs.uv_px.shape),
                            truth_obs.sigma_px, {})
    io.write_observations(tmp_path / "observations.csv", noisy)
    run = yaml.safe_load((out / "config.yaml").read_text(encoding="utf-8"))
    run["camera"]["c_mm"] = 1.2 * PAPER_LENS["c"]  # the default start, 20 % off
    run["input"] = {"observations": str(tmp_path / "observations.csv"),
                    "distances": str(out / "distances.csv")}
    run["adjustment"]["sigma_px"] = 0.05
    run["targets"]["eccentricity"] = "off"  # the truth points are exact centre projections
    run["output"] = {"dir": str(tmp_path / "out")}
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run), encoding="utf-8")
    assert main(["adjust", str(tmp_path / "run.yaml")]) == 0
    res = io.read_json(tmp_path / "out" / "results.json")
    assert res["scale"] == "distances" and len(res["distances"]) == 2
    truth = io.read_reference(out / "truth" / "reference.csv")
    cfg = load(tmp_path / "run.yaml")
    surveyed = adjust(noisy, truth, cfg.camera, cfg.adjustment).to_json()["interior"]["common"]
    for name, value in PAPER_LENS.items():
        entry, ref = res["interior"]["common"][name], surveyed[name]
        # The solution of the surveyed run on the same observations, near the truth.
        assert abs(entry["value"] - ref["value"]) < 1e-3 * ref["std"], name
        assert abs(entry["value"] - value) < 4 * entry["std"], name
    points = io.read_reference(tmp_path / "out" / "points.csv")
    index = truth.index()
    s, _, _ = similarity_transform(points.xyz_m, truth.xyz_m[[index[p] for p in points.ids]])
    assert abs(s - 1) < 1e-4
