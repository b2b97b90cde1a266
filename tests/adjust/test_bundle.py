"""Bundle adjustment against known truth: exact recovery, noise statistics, datum, modes."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import adjust
from pipeline.camera import PARAM_NAMES, get_projection, rotation_matrix
from pipeline.config import AdjustmentConfig
from pipeline.errors import ConvergenceError
from pipeline.io import Reference
from tests.blocks import TRUTH_PARAMS, make_block, room_block, room_exteriors

FAST = AdjustmentConfig(outlier_rejection=False)


def interior_std(results):
    return np.array([results["interior"]["common"][n]["std"] for n in PARAM_NAMES])


@pytest.mark.parametrize("datum", ["free", "control"])
def test_exact_observations_recover_every_parameter(exact_block, datum):
    result = adjust(exact_block.observations, exact_block.reference, exact_block.camera,
                    dataclasses.replace(FAST, datum=datum))
    assert result.converged
    for j, image in enumerate(exact_block.image_names):
        np.testing.assert_allclose(result.camera_params(image), TRUTH_PARAMS, rtol=1e-8, atol=0)
        np.testing.assert_allclose(result.exterior(image)[:3], exact_block.exteriors[j, :3],
                                   atol=1e-8)
        np.testing.assert_allclose(rotation_matrix(result.exterior(image)[3:]),
                                   rotation_matrix(exact_block.exteriors[j, 3:]), atol=1e-9)
    np.testing.assert_allclose(result.points_m, exact_block.reference.xyz_m[
        [exact_block.reference.index()[p] for p in result.point_ids]], atol=1e-9)
    assert result.sigma0_px < 1e-6
    assert np.abs(result.residuals_px).max() < 1e-6


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_converges_from_c_20_percent_off(exact_block, factor):
    camera = dataclasses.replace(exact_block.camera, c_mm=TRUTH_PARAMS[0] * factor)
    result = adjust(exact_block.observations, exact_block.reference, camera, FAST)
    np.testing.assert_allclose(result.camera_params("img00"), TRUTH_PARAMS, rtol=1e-8)


def test_noise_gives_sigma0_and_honest_standard_deviations():
    """sigma0 ~ the noise; (estimate - truth) / std of the camera parameters ~ N(0, 1)."""
    errors, sigma0 = [], []
    for seed in range(20):
        block = room_block(np.random.default_rng(100 + seed), noise_px=0.1)
        result = adjust(block.observations, block.reference, block.camera, FAST)
        std = interior_std(result.to_json())
        errors.append((result.camera_params("img00") - TRUTH_PARAMS) / std)
        sigma0.append(result.sigma0_px)
    assert np.abs(np.array(sigma0) / 0.1 - 1).max() < 0.1
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    assert ((rms > 0.7) & (rms < 1.4)).all(), rms


def test_free_network_keeps_centroid_and_scale_of_start_values():
    rng = np.random.default_rng(7)
    block = room_block(rng, noise_px=0.1)
    start = block.reference.xyz_m + rng.normal(0, 0.01, block.reference.xyz_m.shape)
    reference = dataclasses.replace(block.reference, xyz_m=start)
    result = adjust(block.observations, reference, block.camera, FAST)
    index = reference.index()
    before = start[[index[p] for p in result.point_ids]]
    after = result.points_m
    np.testing.assert_allclose(after.mean(0), before.mean(0), atol=1e-10)
    spread = [np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()) for x in (before, after)]
    assert spread[1] == pytest.approx(spread[0], rel=1e-12)
    # The shape is the observations' and not the start values': closer to the truth.
    truth = block.reference.xyz_m[[index[p] for p in result.point_ids]]
    assert np.abs(after - truth).max() < 0.5 * np.abs(before - truth).max()
    checks = result.to_json()["check_points"]
    assert checks["n"] == len(result.point_ids) and checks["transform"] == "similarity"


def test_per_image_io_recovers_principal_point_drifts():
    """Maas (1998): c, x0, y0 per image, common A, B, C; drifts of the paper's Table 5 size."""
    rng = np.random.default_rng(11)
    exteriors = room_exteriors()
    params = np.tile(TRUTH_PARAMS, (len(exteriors), 1))
    params[:, 1:3] += rng.uniform(-0.015, 0.015, (len(exteriors), 2))
    params[:, 0] += rng.uniform(-0.005, 0.005, len(exteriors))
    block = make_block(rng, room_block(rng).reference.xyz_m, exteriors, params,
                       room_block(rng).camera, noise_px=0.1)
    settings = dataclasses.replace(FAST, interior="per_image_io")
    result = adjust(block.observations, block.reference, block.camera, settings)
    out = result.to_json()
    assert set(out["interior"]["per_image"]["img00"]) == {"c", "x0", "y0"}
    for j, image in enumerate(block.image_names):
        entry = out["interior"]["per_image"][image]
        for k, name in enumerate(("c", "x0", "y0")):
            assert abs(entry[name]["value"] - params[j, k]) < 3 * entry[name]["std"]
    common = out["interior"]["common"]
    for name in ("A1", "A2", "A3"):
        truth = TRUTH_PARAMS[PARAM_NAMES.index(name)]
        assert abs(common[name]["value"] - truth) < 3 * common[name]["std"]
    # The common model cannot absorb the drifts: its sigma0 is clearly worse.
    plain = adjust(block.observations, block.reference, block.camera, FAST)
    assert plain.sigma0_px > 2 * result.sigma0_px


def test_per_image_mode_exact(exact_block):
    settings = dataclasses.replace(FAST, interior="per_image")
    result = adjust(exact_block.observations, exact_block.reference, exact_block.camera,
                    settings)
    for image in exact_block.image_names:
        np.testing.assert_allclose(result.camera_params(image), TRUTH_PARAMS, rtol=1e-7)
    out = result.to_json()
    assert set(out["interior"]["per_image"]["img03"]) == set(PARAM_NAMES)
    assert out["interior"]["common"]["c"]["value"] == pytest.approx(TRUTH_PARAMS[0])


def test_tie_points_absent_from_reference_are_intersected(exact_block):
    ref = exact_block.reference
    keep = np.arange(len(ref.ids)) >= 20  # P0..P19 are unknown to reference.csv
    result = adjust(exact_block.observations, ref.subset(keep), exact_block.camera, FAST)
    out = result.to_json()
    assert out["points"]["P3"]["role"] == "tie"
    assert any("tie points" in w and "P0" in w and "15 more" in w for w in result.warnings)
    # The datum is on the start values of the reference points only, which are exact here.
    np.testing.assert_allclose([out["points"]["P3"][k]["value"] for k in "XYZ"], ref.xyz_m[3],
                               atol=1e-8)


def test_results_json_keys_and_finite_numbers(exact_block):
    block = room_block(np.random.default_rng(2), noise_px=0.1)
    out = adjust(block.observations, block.reference, block.camera, AdjustmentConfig()).to_json()
    required = {"model", "mode", "interior_mode", "converged", "iterations", "sigma0_px",
                "n_observations", "n_unknowns", "redundancy", "interior", "images", "points",
                "object_precision_rms_mm", "correlations", "outliers", "check_points", "camera",
                "parameters_estimated", "datum", "residuals"}
    assert required <= set(out)
    assert set(out["interior"]["common"]) == set(PARAM_NAMES)
    assert set(out["images"]["img00"]) == {"X0", "Y0", "Z0", "omega", "phi", "kappa"}
    assert out["redundancy"] == out["n_observations"] - out["n_unknowns"] + 7
    names = {(c["a"], c["b"]) for c in out["correlations"]}
    assert ("A2", "A3") in names and all(abs(c["r"]) >= 0.7 for c in out["correlations"])

    def walk(x):
        if isinstance(x, dict):
            return all(walk(v) for v in x.values())
        if isinstance(x, list):
            return all(walk(v) for v in x)
        return not isinstance(x, float) or np.isfinite(x)
    assert walk(out)


def test_gimbal_lock_attitude_has_finite_angles(exact_block):
    """Image 2 looks along +X: phi = -100 gon, where omega and kappa are one rotation."""
    out = adjust(exact_block.observations, exact_block.reference, exact_block.camera,
                 FAST).to_json()
    assert abs(abs(out["images"]["img02"]["phi"]["value"]) - 100.0) < 1e-6
    assert all(np.isfinite(v["std"]) for v in out["images"]["img02"].values())


def test_weighted_control_points(exact_block):
    """Datum control: points with sX..sZ are observations, the rest fixed; exact data stays
    exact and the weighted points get a finite precision."""
    ref = exact_block.reference
    sigma = np.full(ref.sigma_m.shape, np.nan)
    sigma[:50] = 0.002
    roles = ["control"] * 100 + ["check"] * (len(ref.ids) - 100)
    ref = Reference(ref.ids, ref.xyz_m, sigma, tuple(roles))
    result = adjust(exact_block.observations, ref, exact_block.camera,
                    dataclasses.replace(FAST, datum="control"))
    out = result.to_json()
    assert out["points"]["P0"]["X"]["std"] > 0 and out["points"]["P60"]["X"]["std"] == 0
    assert out["points"]["P120"]["role"] == "check" and out["points"]["P120"]["X"]["std"] > 0
    assert out["check_points"]["n"] == len(ref.ids) - 100
    assert max(out["check_points"]["rms_mm"].values()) < 1e-5



def test_warm_start_from_a_result(exact_block):
    first = adjust(exact_block.observations, exact_block.reference, exact_block.camera, FAST)
    again = adjust(exact_block.observations, exact_block.reference, exact_block.camera, FAST,
                   initial=first)
    assert again.iterations <= 2
    np.testing.assert_allclose(again.camera_params("img04"), TRUTH_PARAMS, rtol=1e-8)


def test_zero_baseline_is_a_convergence_error(exact_block):
    """All stations at one place: no point can be intersected."""
    ext = room_exteriors()
    ext[:, :3] = ext[0, :3]
    block = make_block(np.random.default_rng(0), exact_block.reference.xyz_m, ext, TRUTH_PARAMS,
                       exact_block.camera)
    with pytest.raises(ConvergenceError):  # from the start resections: the solution wanders
        adjust(block.observations, block.reference, block.camera, FAST)
    start = {"exteriors": dict(zip(block.image_names, ext))}  # exact: rays exactly parallel
    with pytest.raises(ConvergenceError, match="points P.* cannot be intersected"):
        adjust(block.observations, block.reference, block.camera, FAST, initial=start)


@pytest.mark.parametrize("model", ["perspective", "equidistant", "orthographic",
                                   "stereographic"])
def test_exact_recovery_for_every_model(model):
    rng = np.random.default_rng(8)
    camera = dataclasses.replace(room_block(rng).camera, model=model)
    points = room_block(rng, n_points=300).reference.xyz_m
    limit = {"perspective": 75.0, "orthographic": 85.0}.get(model, 95.0)
    # The paper's distortion is that of a 16 mm image radius: rescale it to this model's.
    r_max = min(get_projection(model).radius(np.radians(limit), 8.0), 21.6)
    truth = TRUTH_PARAMS.copy()
    truth[3:6] *= (16.0 / r_max) ** np.array([2, 4, 6])
    truth[6:8] *= 16.0 / r_max
    block = make_block(rng, points, room_exteriors(), truth, camera, max_incidence_deg=limit)
    result = adjust(block.observations, block.reference, camera, FAST)
    np.testing.assert_allclose(result.camera_params("img05"), truth, rtol=1e-8)


def test_check_points_after_free_network(exact_block):
    """Check points whose reference coordinates are 5 mm off in X: the similarity transform
    fitted on the other points shows exactly that offset, the rest agree."""
    ref = exact_block.reference
    roles = tuple("check" if i % 7 == 0 else "control" for i in range(len(ref.ids)))
    xyz = ref.xyz_m.copy()
    xyz[np.array(roles) == "check", 0] += 0.005
    ref = Reference(ref.ids, xyz, ref.sigma_m, roles)
    out = adjust(exact_block.observations, ref, exact_block.camera, FAST).to_json()
    checks = out["check_points"]
    assert checks["n"] == roles.count("check") and checks["transform"] == "similarity"
    assert checks["fitted_on"] == len(roles) - roles.count("check")
    assert checks["rms_mm"]["X"] == pytest.approx(5.0, abs=1e-6)
    assert checks["rms_mm"]["Y"] < 1e-6 and checks["rms_mm"]["Z"] < 1e-6
    assert checks["points"]["P7"]["dX"] == pytest.approx(-5.0, abs=1e-6)
