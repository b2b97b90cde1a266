"""Spatial resection (paper Table 1 ladder) and the handling of bad input."""

import dataclasses
import logging

import numpy as np
import pytest

from pipeline.adjust import adjust
from pipeline.camera import PARAM_INDEX, PARAM_NAMES, parameter_vector
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.errors import InputError
from pipeline.io import Observations, Reference
from tests.blocks import TRUTH_PARAMS, make_block, room_block, room_exteriors

LADDER = {"io": ("c", "x0", "y0"), "+A": ("c", "x0", "y0", "A1", "A2", "A3"),
          "+B": ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2"),
          "+C": ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2", "C1", "C2")}
RESECTION = AdjustmentConfig(mode="resection", outlier_rejection=False)


def one_image(block, name="img00"):
    return block.observations.subset(np.array(block.observations.images) == name)


@pytest.mark.parametrize("ladder", list(LADDER))
def test_resection_ladder_exact(ladder):
    """With the truth restricted to the estimated parameters (others zero), exact data give
    the parameters back, the others stay fixed with std 0."""
    names = LADDER[ladder]
    truth = parameter_vector({n: TRUTH_PARAMS[PARAM_INDEX[n]] for n in names})
    rng = np.random.default_rng(1)
    block = room_block(rng, n_points=250, params=truth)
    settings = dataclasses.replace(RESECTION, parameters=names)
    result = adjust(one_image(block, "img06"), block.reference, block.camera, settings)
    np.testing.assert_allclose(result.camera_params("img06"), truth, rtol=1e-8, atol=1e-15)
    out = result.to_json()
    assert out["mode"] == "resection" and out["parameters_estimated"] == list(names)
    fixed = [n for n in PARAM_NAMES if n not in names]
    assert len(fixed) == 10 - len(names)
    assert all(out["interior"]["common"][n]["std"] == 0 for n in fixed)
    assert out["n_unknowns"] == 6 + len(names)
    assert "check_points" not in out


def test_resection_with_weighted_control_points():
    """Reference coordinates with 1 mm noise and sX..sZ = 1 mm are observations too."""
    rng = np.random.default_rng(2)
    block = room_block(rng, n_points=200, noise_px=0.1)
    sigma = np.full(block.reference.sigma_m.shape, 0.001)
    xyz = block.reference.xyz_m + rng.normal(0, 0.001, sigma.shape)
    ref = dataclasses.replace(block.reference, sigma_m=sigma, xyz_m=xyz)
    result = adjust(one_image(block), ref, block.camera, RESECTION)
    out = result.to_json()
    assert out["n_unknowns"] == 16 + 3 * len(out["points"])
    assert out["object_precision_rms_mm"]["X"] < 1.0
    assert 0.8 < result.sigma0_px / 0.1 < 1.2


def test_resection_refuses_several_images(exact_block):
    with pytest.raises(InputError, match="img00, img01"):
        adjust(exact_block.observations, exact_block.reference, exact_block.camera, RESECTION)


def test_resection_too_few_points(exact_block):
    obs = one_image(exact_block).subset(np.arange(len(one_image(exact_block))) < 7)
    with pytest.raises(InputError, match="img00: 7 points, fewer than the 9"):
        adjust(obs, exact_block.reference, exact_block.camera, RESECTION)


def test_resection_collinear_points():
    camera = CameraConfig(4500, 3000, 0.008, "equisolid", 8.0)
    xyz = np.stack([np.linspace(-1, 1, 12), np.zeros(12), np.full(12, 3.0)], 1)
    ids = tuple(f"Q{i}" for i in range(12))
    ref = Reference(ids, xyz, np.full((12, 3), np.nan), ("control",) * 12)
    uv = np.stack([np.linspace(1000, 3500, 12), np.full(12, 1500.0)], 1)
    obs = Observations(("a",) * 12, ids, uv, np.full((12, 2), np.nan), {})
    with pytest.raises(InputError, match="image a: .*collinear"):
        adjust(obs, ref, camera, RESECTION)


def test_unknown_ids_are_named_and_left_out(exact_block, caplog):
    obs = one_image(exact_block)
    ref = exact_block.reference.subset(np.arange(len(exact_block.reference.ids)) != 5)
    with caplog.at_level(logging.WARNING):
        result = adjust(obs, ref, exact_block.camera, RESECTION)
    assert any("P5" in w for w in result.warnings) and "P5" in caplog.text


def test_nan_and_duplicate_observations_are_errors(exact_block):
    obs = exact_block.observations
    uv = obs.uv_px.copy()
    uv[3, 1] = np.nan
    bad = Observations(obs.images, obs.ids, uv, obs.sigma_px, {})
    with pytest.raises(InputError, match=f"image {obs.images[3]}: point {obs.ids[3]}"):
        adjust(bad, exact_block.reference, exact_block.camera, AdjustmentConfig())
    twice = Observations(obs.images + obs.images[:1], obs.ids + obs.ids[:1],
                         np.vstack([obs.uv_px, obs.uv_px[:1]]),
                         np.vstack([obs.sigma_px, obs.sigma_px[:1]]), {})
    with pytest.raises(InputError, match="observed twice"):
        adjust(twice, exact_block.reference, exact_block.camera, AdjustmentConfig())


def test_perspective_drops_points_behind_with_a_warning():
    """A perspective camera images only rays under 90 degrees: observations of points behind
    it (here measurements of points behind the camera) are left out with a warning naming
    image and id; the rest adjusts exactly."""
    rng = np.random.default_rng(3)
    camera = CameraConfig(4500, 3000, 0.008, "perspective", 8.0)
    points = room_block(rng, n_points=600).reference.xyz_m
    truth = parameter_vector(c=8.2, x0=0.05)
    block = make_block(rng, points, room_exteriors()[:1], truth, camera, min_rays=1)
    ids = set(block.observations.ids)
    behind = [f"P{i}" for i in range(len(points)) if f"P{i}" not in ids][:300]
    p_cam = (points - room_exteriors()[0, :3]) @ np.eye(3)  # camera 0 looks straight up
    behind = [pid for pid in behind if p_cam[int(pid[1:]), 2] < 0][:5]
    assert len(behind) == 5
    obs = block.observations
    uv = np.vstack([obs.uv_px, rng.uniform([0, 0], [4499, 2999], (5, 2))])
    obs = Observations(obs.images + ("img00",) * 5, obs.ids + tuple(behind), uv,
                       np.full((len(uv), 2), np.nan), {})
    settings = dataclasses.replace(RESECTION, parameters=("c", "x0", "y0"))
    result = adjust(obs, block.reference, camera, settings)
    assert len(result.warnings) == 1 and "perspective" in result.warnings[0]
    assert all(f"img00/{pid}" in result.warnings[0] for pid in behind)
    assert result.used.sum() == len(obs) - 5
    np.testing.assert_allclose(result.camera_params("img00"), truth, atol=1e-9)


def test_coincident_reference_points_are_an_error(exact_block):
    ref = exact_block.reference
    obs = one_image(exact_block)
    a, b = (ref.index()[i] for i in obs.ids[:2])
    xyz = ref.xyz_m.copy()
    xyz[b] = xyz[a]
    with pytest.raises(InputError, match=f"{ref.ids[min(a, b)]}, {ref.ids[max(a, b)]} have "
                                         "the same coordinates"):
        adjust(obs, dataclasses.replace(ref, xyz_m=xyz), exact_block.camera, RESECTION)
