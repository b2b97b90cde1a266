"""Eccentricity of circular targets against a brute-force rasterised disc image, all models."""

import numpy as np
import pytest

from pipeline.camera import MODEL_NAMES, Camera, parameter_vector, project, project_with_jacobians
from pipeline.camera.eccentricity import (
    disc_image_mm,
    eccentricity_mm,
    eccentricity_object_mm,
    mm_to_px_offset,
    plane_axes,
)
from pipeline.synth.config import PAPER_LENS, TruthCameraConfig
from pipeline.synth.scene import truth_principal_distance

PIXEL_MM = 0.008
LENS = {**PAPER_LENS, "c": 8.0}
# Incidence of the disc centre per model: past 90 degrees where the model images it.
INCIDENCES_DEG = {"perspective": (0.0, 35.0, 55.0), "orthographic": (0.0, 40.0, 70.0),
                  "equidistant": (0.0, 60.0, 100.0, 120.0), "equisolid": (0.0, 60.0, 100.0, 120.0),
                  "stereographic": (0.0, 60.0, 100.0, 120.0)}
OUTWARDS = {"perspective": 1, "stereographic": 1, "equisolid": -1, "orthographic": -1}


def camera(model):
    """The paper's lens with c matched per model so that 120 degrees (or the model's limit)
    stays inside the sensor height: the distortion polynomial does not fold there."""
    c = truth_principal_distance(TruthCameraConfig(model=model, field_of_view_deg=240.0))
    return Camera(model, 4500, 3000, PIXEL_MM, parameter_vector({**PAPER_LENS, "c": c}))


def direction(alpha_deg, azimuth_deg):
    a, t = np.radians(alpha_deg), np.radians(azimuth_deg)
    return np.array([np.sin(a) * np.cos(t), np.sin(a) * np.sin(t), -np.cos(a)])


def disc(alpha_deg, azimuth_deg, distance, tilt_deg):
    """A disc centre and its normal: facing the camera, then tilted about an axis across."""
    d = direction(alpha_deg, azimuth_deg)
    centre = distance * d
    a, _ = plane_axes(d)
    t = np.radians(tilt_deg)
    return centre, -(np.cos(t) * d) + np.sin(t) * a


def brute_force_offset_mm(model, params, centre, normal, radius, n_radial=48, n_angular=360):
    """Centroid of the disc's image by integrating over the disc itself: a dense polar grid of
    disc points (Gauss-Legendre in radius), each projected exactly and weighted by the image
    area it covers (|det| of the projection's Jacobian on the plane); minus the projected
    centre, and the image's area. Independent of the rim polygon."""
    nodes, weights = np.polynomial.legendre.leggauss(n_radial)
    rho, w_rho = radius * (nodes + 1) / 2, radius * weights / 2
    theta = np.linspace(0.0, 2 * np.pi, n_angular, endpoint=False)
    a, b = plane_axes(normal)
    ring = np.cos(theta)[:, None] * a + np.sin(theta)[:, None] * b
    points = centre + rho[:, None, None] * ring[None]
    xy, ok, _, dq_dpoint = project_with_jacobians(model, points, params)
    assert ok.all()
    area = np.abs(np.linalg.det(dq_dpoint @ np.stack([a, b], -1)))
    w = area * (rho * w_rho)[:, None] * (2 * np.pi / n_angular)
    xy_c, _ = project(model, centre, params)
    return (xy * w[..., None]).sum((0, 1)) / w.sum() - xy_c, w.sum()


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_offset_matches_a_rasterised_disc(model):
    cam = camera(model)
    for alpha in INCIDENCES_DEG[model]:
        for azimuth, tilt in ((30.0, 0.0), (200.0, 50.0)):
            centre, normal = disc(alpha, azimuth, 1.0, tilt)
            offset, area, valid = disc_image_mm(model, centre, normal, 0.08, cam.params)
            assert valid
            reference, ref_area = brute_force_offset_mm(model, cam.params, centre, normal, 0.08)
            assert abs(area / ref_area - 1) < 1e-5
            error_px = np.hypot(*(offset - reference)) / PIXEL_MM
            size_px = np.hypot(*offset) / PIXEL_MM
            assert error_px < 1e-3 * size_px + 1e-5, (alpha, azimuth, tilt, offset, reference)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_fronto_parallel_disc_on_the_axis_has_none(model):
    # Radial distortion, affinity and the principal point keep the symmetry; decentering not.
    lens = {**LENS, "B1": 0.0, "B2": 0.0}
    offset, valid = eccentricity_mm(model, [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], 0.1,
                                    parameter_vector(lens))
    assert valid and np.abs(offset).max() < 1e-12


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_symmetries(model):
    radial_only = parameter_vector(c=8.0, A1=LENS["A1"], A2=LENS["A2"])
    alpha = INCIDENCES_DEG[model][-1]
    centre, normal = disc(alpha, 0.0, 1.0, 0.0)  # facing the camera, in the x-z plane
    offset, _ = eccentricity_mm(model, centre, normal, 0.05, radial_only)
    # Facing the projection centre: the offset is radial, outwards where r(alpha) is convex
    # (tan, tan(alpha / 2)) and inwards where it is concave (sin, sin(alpha / 2)); for a
    # linear r (equidistant) the distortion decides.
    assert abs(offset[1]) < 1e-9 * abs(offset[0])
    assert np.sign(offset[0]) == OUTWARDS.get(model, np.sign(offset[0]))
    # Rotating the scene about the optical axis rotates the offset with it.
    tilted_c, tilted_n = disc(alpha, 0.0, 1.0, 35.0)
    base, _ = eccentricity_mm(model, tilted_c, tilted_n, 0.05, radial_only)
    turn = np.radians(70.0)
    rz = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    turned, _ = eccentricity_mm(model, rz @ tilted_c, rz @ tilted_n, 0.05, radial_only)
    np.testing.assert_allclose(turned, rz[:2, :2] @ base, atol=1e-12)
    # Mirroring y mirrors the offset; the disc's size enters squared.
    mirror = np.array([1.0, -1.0, 1.0])
    mirrored, _ = eccentricity_mm(model, tilted_c * mirror, tilted_n * mirror, 0.05, radial_only)
    np.testing.assert_allclose(mirrored, base * [1.0, -1.0], atol=1e-12)
    half, _ = eccentricity_mm(model, tilted_c, tilted_n, 0.025, radial_only)
    np.testing.assert_allclose(half, base / 4, rtol=0.02, atol=1e-12)


def test_vectorised_over_observations_and_object_space():
    rng = np.random.default_rng(3)
    n = 50
    alpha, azimuth = rng.uniform(0, 95, n), rng.uniform(0, 360, n)
    centres = np.array([disc(a, t, 2.0, 0.0)[0] for a, t in zip(alpha, azimuth)])
    normals = -centres / np.linalg.norm(centres, axis=1, keepdims=True)
    params = np.repeat(parameter_vector(LENS)[None], n, axis=0)
    offsets, valid = eccentricity_mm("equisolid", centres, normals, np.full(n, 0.02), params)
    one, _ = eccentricity_mm("equisolid", centres[7], normals[7], 0.02, params[7])
    assert offsets.shape == (n, 2) and valid.all()
    np.testing.assert_allclose(offsets[7], one, atol=1e-15)
    # The same discs in object space, seen from a camera at X0 looking up (omega = 200 gon).
    exterior = np.array([0.5, -0.2, 1.3, np.pi, 0.0, 0.0])
    r = np.diag([1.0, -1.0, -1.0])
    obj, _ = eccentricity_object_mm("equisolid", centres @ r.T + exterior[:3], normals @ r.T,
                                    0.02, exterior, params)
    np.testing.assert_allclose(obj, offsets, atol=1e-12)


def test_invalid_where_the_rim_leaves_the_model():
    # A perspective camera cannot image a disc straddling 90 degrees.
    centre, normal = disc(89.9, 0.0, 1.0, 0.0)
    _, valid = eccentricity_mm("perspective", centre, normal, 0.05, parameter_vector(c=8.0))
    assert not valid


def test_pixel_offsets_flip_y():
    np.testing.assert_allclose(mm_to_px_offset([0.008, 0.016], 0.008), [1.0, -2.0])


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_rim_samples_keep_the_centroid_within_their_tolerance(model):
    """The corrections of a block sample each rim as finely as its image's size needs
    (pipeline.adjust.eccentricity.rim_samples): against a 1024-point rim, from 1 px to
    about 100 px, head-on to 80 degrees of tilt, out to the model's incidence limit."""
    from pipeline.adjust.eccentricity import RIM_SAMPLES, RIM_TOL_PX, rim_samples

    cam = camera(model)
    used = set()
    for alpha in np.linspace(0.0, INCIDENCES_DEG[model][-1], 5):
        for azimuth, tilt in ((30.0, 0.0), (200.0, 50.0), (110.0, 80.0)):
            centre, normal = disc(alpha, azimuth, 1.0, tilt)
            for radius in (0.002, 0.008, 0.03, 0.08):
                fine = disc_image_mm(model, centre, normal, radius, cam.params, samples=1024)
                diameter_px = np.sqrt(4 * fine.area_mm2 / np.pi) / PIXEL_MM
                n = int(rim_samples(np.array([diameter_px]))[0])
                image = disc_image_mm(model, centre, normal, radius, cam.params, samples=n)
                error_px = np.hypot(*(image.offset_mm - fine.offset_mm)) / PIXEL_MM
                if n < RIM_SAMPLES[-1]:  # the finest is what it always was (1e-4 px at 250)
                    assert error_px < RIM_TOL_PX, (alpha, tilt, radius, diameter_px, n)
                used.add(n)
    assert len(used) >= 3  # the sizes span several sample counts
