"""Calibration without a survey: bootstrap from the observations alone, free network, scale
from distances, points.csv; against the block's truth and the same block with its reference."""

import dataclasses

import numpy as np
import pytest

from pipeline import io
from pipeline.adjust import adjust
from pipeline.adjust.unsurveyed import adjust_unsurveyed
from pipeline.camera import PARAM_NAMES
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.errors import InputError
from pipeline.orient.bootstrap import bootstrap
from pipeline.orient.geometry import similarity_transform
from tests.blocks import (
    TRUTH_PARAMS,
    box_points,
    crowded_points,
    make_block,
    room_block,
    room_exteriors,
)

SETTINGS = AdjustmentConfig()


@pytest.fixture(scope="module")
def block():
    return room_block(np.random.default_rng(5), noise_px=0.1)


def off(block, factor):
    """The block's nominal camera with c `factor` x the truth (the default start: 20 % off)."""
    return dataclasses.replace(block.camera, c_mm=float(block.params[0, 0]) * factor)


def distances(block, pairs, tmp_path, sd_m=1e-4):
    index = block.reference.index()
    xyz = block.reference.xyz_m
    lines = ["id1,id2,distance_m,sd_m"] + [
        f"{a},{b},{float(np.linalg.norm(xyz[index[a]] - xyz[index[b]]))!r},{sd_m}"
        for a, b in pairs]
    path = tmp_path / "distances.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return io.read_distances(path)


def truth_of(block, ids):
    index = block.reference.index()
    return block.reference.xyz_m[[index[p] for p in ids]]


def common(results):
    return {n: results["interior"]["common"][n] for n in PARAM_NAMES}


@pytest.fixture(scope="module")
def surveyed(block):
    return adjust(block.observations, block.reference, off(block, 1.2), SETTINGS).to_json()


@pytest.mark.parametrize("factor", [1.2, 0.8])
def test_camera_within_3_std_of_truth_and_as_with_the_survey(block, surveyed, factor):
    out = adjust_unsurveyed(block.observations, off(block, factor), SETTINGS).results.to_json()
    assert out["converged"] and out["scale"] == "arbitrary"
    assert "check_points" not in out
    for k, (name, entry) in enumerate(common(out).items()):
        assert abs(entry["value"] - block.params[0, k]) < 3 * entry["std"], name
        # Camera parameters do not depend on the datum: the same as with the reference.
        ref = common(surveyed)[name]
        assert abs(entry["value"] - ref["value"]) < 1e-3 * ref["std"], name
        assert entry["std"] == pytest.approx(ref["std"], rel=1e-3), name


def test_bootstrap_recovers_the_block_shape_from_a_wrong_c(block):
    boot = bootstrap(block.observations, off(block, 1.2))
    assert len(boot.exteriors) == 10 and not boot.left_out
    assert len(boot.reference.ids) == len(block.reference.ids)
    assert abs(boot.c_mm / block.params[0, 0] - 1) < 0.12  # from 20 % off; distortion remains
    truth = truth_of(block, boot.reference.ids)
    s, rot, t = similarity_transform(boot.reference.xyz_m, truth)
    rms = np.sqrt(((s * boot.reference.xyz_m @ rot.T + t - truth) ** 2).sum(1).mean())
    assert rms < 0.15  # metres in a 4 x 5 x 3 m room: start values, not results


def test_one_distance_scales_points_and_std(block, surveyed, tmp_path):
    tape = distances(block, [("P3", "P7")], tmp_path)
    out = adjust_unsurveyed(block.observations, off(block, 1.2), SETTINGS, tape)
    res = out.results.to_json()
    assert res["scale"] == "distances" and res["distances"][0]["residual_mm"] == \
        pytest.approx(0.0, abs=1e-6)
    truth = truth_of(block, out.points.ids)
    s, _, _ = similarity_transform(out.points.xyz_m, truth)
    assert abs(s - 1.0) < 1e-4
    # The a posteriori std of the scale reflects the 0.1 mm tape over 4 m and the points.
    assert 2e-5 < res["scale_factor"]["std"] < 2e-4
    # Object point precision in metres, as in the run with the surveyed reference (in total:
    # the bootstrap's axes are not the room's).
    def total(results):
        return np.linalg.norm(list(results["object_precision_rms_mm"].values()))
    assert total(res) == pytest.approx(total(surveyed), rel=0.01)
    sx = np.array([res["points"][p]["X"]["std"] for p in out.points.ids])
    assert np.allclose(out.points.sigma_m[:, 0], sx)


def test_points_csv_serves_as_reference_of_a_later_run(block, tmp_path):
    tape = distances(block, [("P3", "P7"), ("P10", "P50")], tmp_path)
    first = adjust_unsurveyed(block.observations, off(block, 1.2), SETTINGS, tape)
    io.write_reference(tmp_path / "points.csv", first.points)
    reference = io.read_reference(tmp_path / "points.csv")
    assert set(reference.roles) == {"tie"} and np.isfinite(reference.sigma_m).all()
    again = adjust(block.observations, reference, off(block, 1.2), SETTINGS).to_json()
    for name, entry in common(again).items():
        assert entry["value"] == pytest.approx(common(first.results.to_json())[name]["value"],
                                               abs=1e-3 * entry["std"]), name
    # Same frame and scale: the later run's points are the first run's.
    later = np.array([[again["points"][p][a]["value"] for a in "XYZ"] for p in reference.ids])
    assert np.abs(later - reference.xyz_m).max() < 1e-6


def test_wrong_coded_ids_are_found(block):
    obs = block.observations
    rng = np.random.default_rng(7)
    wrong = rng.choice(len(obs), 20, replace=False)
    ids = list(obs.ids)
    taken = {(obs.images[i], obs.ids[i]) for i in range(len(obs))}
    for i in wrong:  # a misread marker: an id of the block that this image does not see
        ids[i] = next(p for p in block.reference.ids if (obs.images[i], p) not in taken)
        taken.add((obs.images[i], ids[i]))
    bad = io.Observations(obs.images, tuple(ids), obs.uv_px, obs.sigma_px, {})
    out = adjust_unsurveyed(bad, off(block, 1.2), SETTINGS).results.to_json()
    removed = {(o["image"], o["id"]) for o in out["outliers"]}
    assert {(obs.images[i], ids[i]) for i in wrong} <= removed
    for k, (name, entry) in enumerate(common(out).items()):
        assert abs(entry["value"] - block.params[0, k]) < 3 * entry["std"], name


def test_bad_input_has_a_one_line_reason(block, tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("id1,id2,distance_m\nP3,P7,0\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"d.csv:2: distance_m must be positive"):
        io.read_distances(path)
    path.write_text("id1,id2,distance_m\nP3,P7,1.0\nP3,nowhere,2.0\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"d.csv:3: id 'nowhere' is not a target"):
        adjust_unsurveyed(block.observations, off(block, 1.2), SETTINGS, io.read_distances(path))
    one = block.observations.subset(np.array(block.observations.images) == "img00")
    with pytest.raises(InputError, match="at least two images sharing targets"):
        adjust_unsurveyed(one, block.camera, SETTINGS)
    far = block.observations.subset(np.isin(block.observations.images, ("img00", "img01")))
    apart = io.Observations(far.images, tuple(f"{i}{p}" for i, p in zip(far.images, far.ids)),
                            far.uv_px, far.sigma_px, {})
    with pytest.raises(InputError, match="no two images share 12 targets"):
        adjust_unsurveyed(apart, block.camera, SETTINGS)
    with pytest.raises(InputError, match="datum control needs input.reference"):
        adjust_unsurveyed(block.observations, block.camera,
                          dataclasses.replace(SETTINGS, datum="control"))


@pytest.mark.slow
@pytest.mark.parametrize("factor", [1.2, 0.8])
def test_bootstrap_succeeds_for_20_seeds(factor):
    for seed in range(20):
        blk = room_block(np.random.default_rng(100 + seed), noise_px=0.1)
        out = adjust_unsurveyed(blk.observations, off(blk, factor), SETTINGS).results.to_json()
        for k, (name, entry) in enumerate(common(out).items()):
            assert abs(entry["value"] - blk.params[0, k]) < 4 * entry["std"], (seed, name)


def test_uncoded_targets_matched_after_the_coded_bootstrap():
    """140 coded targets orient the block from c 20 % off; 330 uncoded ones (80 of them 10-20
    mm from another) are matched over the oriented images with no wrong id."""
    size = (4.0, 5.0, 3.0)
    rng = np.random.default_rng(50)
    points = np.vstack([box_points(rng, 140, size), crowded_points(rng, 250, size, 80,
                                                                   (0.01, 0.02))])
    camera = CameraConfig(4500, 3000, 0.008, "equisolid", 1.2 * TRUTH_PARAMS[0])
    block = make_block(rng, points, room_exteriors(size), TRUTH_PARAMS, camera, 0.1)
    obs = block.observations
    coded = np.array([int(p[1:]) < 140 for p in obs.ids])
    discs = obs.subset(~coded)
    unidentified = io.Observations(discs.images, tuple(f"?{k}" for k in range(len(discs))),
                                   discs.uv_px, discs.sigma_px, {})
    out = adjust_unsurveyed(obs.subset(coded), camera, SETTINGS, unidentified=unidentified)
    truth = {(i, tuple(uv)): p for i, uv, p in zip(discs.images, discs.uv_px, discs.ids)}
    groups = {}
    for image, pid, uv in zip(out.observations.images, out.observations.ids,
                              out.observations.uv_px):
        if pid.startswith("u"):
            groups.setdefault(pid, set()).add(truth[(image, tuple(uv))])
    assert all(len(g) == 1 for g in groups.values())
    found = [next(iter(g)) for g in groups.values()]
    assert len(found) == len(set(found))
    seen3 = {p for p, c in zip(*np.unique(discs.ids, return_counts=True)) if c >= 3}
    assert len(set(found) & seen3) >= 0.95 * len(seen3)
    res = out.results.to_json()
    assert res["uncoded"]["identified_targets"] == len(groups)
    assert set(res["points"]) >= set(groups)
    for k, name in enumerate(PARAM_NAMES):
        entry = res["interior"]["common"][name]
        assert abs(entry["value"] - TRUTH_PARAMS[k]) < 4 * entry["std"], name


def test_the_scale_reaches_the_pose_covariance(block, surveyed, tmp_path):
    tape = distances(block, [("P3", "P7")], tmp_path)
    res = adjust_unsurveyed(block.observations, off(block, 1.2), SETTINGS, tape).results
    cov, ref = res.covariance, surveyed["covariance"]
    assert cov["labels"] == ref["labels"]
    # Gauge-free enough to compare: the translation variances in metres^2 (trace) and the
    # camera block, as with the surveyed reference.
    ours, theirs = np.array(cov["matrix"]), np.array(ref["matrix"])
    assert np.trace(ours[:3, :3]) == pytest.approx(np.trace(theirs[:3, :3]), rel=0.05)
    assert np.allclose(np.diag(ours)[6:], np.diag(theirs)[6:], rtol=0.01)
