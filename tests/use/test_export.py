"""Exports reproduce our projection in the other software's own code within the reported fit
error, refuse what they cannot represent, and our camera file round-trips."""

import json

import cv2
import numpy as np
import pytest

from pipeline.camera import Camera, incidence_angle, parameter_vector
from pipeline.cli import main as cli_main
from pipeline.use.camera_file import load_cameras
from pipeline.use.export import to_opencv_frame
from pipeline.use.rectify import remap_tables
from pipeline.use.views import PerspectiveView, view_rotation
from tests.use.scenes import fisheye_camera, write_results

# An equisolid lens of c = 12 mm on a 24 x 16 mm sensor: 73 deg in the corners.
NARROW = Camera("equisolid", 600, 400, 0.04, parameter_vector(
    c=12.0, x0=0.05, y0=-0.03, A1=1e-4, A2=-2e-7, B1=1e-5, B2=-1e-5, C1=1e-4, C2=-5e-5))
# A wide-angle perspective lens with strong barrel distortion, 43 deg in the corners.
PINHOLE = Camera("perspective", 600, 400, 0.01, parameter_vector(
    c=4.0, x0=0.02, A1=-3e-3, A2=2e-5, B1=1e-5, B2=-2e-5))


def _read_storage(path):
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    data = {key: storage.getNode(key) for key in ("image_width", "image_height", "K", "D",
                                                 "fov_deg", "fit_rms_px", "fit_max_px")}
    out = {k: (node.mat() if k in ("K", "D") else node.real()) for k, node in data.items()}
    storage.release()
    return out


def _random_field_rays(camera, field_deg, rng, n=4000):
    """Rays through random sensor pixels within the field: not the fit's own grid."""
    uv = rng.uniform([0, 0], [camera.width_px - 1, camera.height_px - 1], (n, 2))
    rays, valid = camera.unproject_px(uv)
    rays = rays[valid & (np.degrees(incidence_angle(rays)) <= field_deg)]
    return rays, camera.project_px(rays)[0]


def _export(tmp_path, camera, fmt, *extra, name="out.yaml"):
    results = write_results(tmp_path / "results.json", camera)
    out = tmp_path / name
    return cli_main(["export", str(results), "--to", fmt, "--out", str(out), *extra]), out


@pytest.mark.parametrize("camera", [NARROW, PINHOLE], ids=["equisolid", "perspective"])
def test_opencv_fisheye_export_reproduces_our_projection(tmp_path, camera):
    code, out = _export(tmp_path, camera, "opencv-fisheye")
    assert code == 0
    data = _read_storage(out)
    assert (data["image_width"], data["image_height"]) == (camera.width_px, camera.height_px)
    assert data["K"].shape == (3, 3) and data["D"].shape == (4, 1)
    rays, uv = _random_field_rays(camera, data["fov_deg"] / 2, np.random.default_rng(3))
    theirs, _ = cv2.fisheye.projectPoints(to_opencv_frame(rays).reshape(-1, 1, 3), np.zeros(3),
                                          np.zeros(3), data["K"], data["D"])
    error = np.linalg.norm(theirs.reshape(-1, 2) - uv, axis=1)
    assert data["fit_max_px"] < 0.5  # B and C are not in the OpenCV model; the rest fits
    assert error.max() <= 1.05 * data["fit_max_px"] + 1e-3
    assert np.sqrt(np.mean(error**2)) <= 1.2 * data["fit_rms_px"] + 1e-4


def test_opencv_fisheye_fits_a_purely_radial_lens_closely(tmp_path):
    radial = Camera("equisolid", 600, 400, 0.04, parameter_vector(c=12.0, x0=0.05, A1=1e-4))
    code, out = _export(tmp_path, radial, "opencv-fisheye")
    assert code == 0 and _read_storage(out)["fit_max_px"] < 0.02


def test_opencv_fisheye_refuses_a_field_beyond_90_degrees(tmp_path, capsys):
    code, out = _export(tmp_path, fisheye_camera(), "opencv-fisheye")
    assert code == 1 and not out.exists()
    err = capsys.readouterr().err
    assert "beyond 90 deg" in err and "holds up to" in err and "--max-incidence-deg" in err
    code, out = _export(tmp_path, fisheye_camera(), "opencv-fisheye", "--max-incidence-deg", "80")
    assert code == 0
    data = _read_storage(out)
    assert data["fov_deg"] == pytest.approx(160.0)
    rays, uv = _random_field_rays(fisheye_camera(), 80.0, np.random.default_rng(4))
    theirs, _ = cv2.fisheye.projectPoints(to_opencv_frame(rays).reshape(-1, 1, 3), np.zeros(3),
                                          np.zeros(3), data["K"], data["D"])
    assert np.linalg.norm(theirs.reshape(-1, 2) - uv, axis=1).max() <= 1.05 * data["fit_max_px"]


def test_opencv_rational_export_reproduces_a_narrow_lens(tmp_path):
    code, out = _export(tmp_path, PINHOLE, "opencv")
    assert code == 0
    data = _read_storage(out)
    assert data["D"].shape == (8, 1)
    rays, uv = _random_field_rays(PINHOLE, data["fov_deg"] / 2, np.random.default_rng(5))
    theirs, _ = cv2.projectPoints(to_opencv_frame(rays).reshape(-1, 1, 3), np.zeros(3),
                                  np.zeros(3), data["K"], data["D"])
    error = np.linalg.norm(theirs.reshape(-1, 2) - uv, axis=1)
    assert data["fit_max_px"] < 0.01  # the rational model holds Brown's radial and tangential
    assert error.max() <= 1.05 * data["fit_max_px"] + 1e-6


def test_export_refuses_a_fit_outside_the_tolerance(tmp_path, capsys):
    code, _ = _export(tmp_path, NARROW, "opencv-fisheye", "--tolerance-px", "0.05")
    assert code == 1
    err = capsys.readouterr().err
    assert "misses our model by up to" in err and "holds up to" in err


def test_colmap_cameras_use_colmaps_pixel_origin(tmp_path):
    per_image = {"img7": {"c": {"value": 12.1, "std": 0.0}}}
    results = write_results(tmp_path / "results.json", NARROW, per_image=per_image)
    assert cli_main(["export", str(results), "--to", "colmap", "--out",
                     str(tmp_path / "cameras.txt")]) == 0
    assert cli_main(["export", str(results), "--to", "opencv-fisheye", "--out",
                     str(tmp_path / "cv.yaml")]) == 0
    lines = [ln.split() for ln in (tmp_path / "cameras.txt").read_text().splitlines()
             if not ln.startswith("#")]
    assert [ln[:4] for ln in lines] == [["1", "OPENCV_FISHEYE", "600", "400"],
                                        ["2", "OPENCV_FISHEYE", "600", "400"]]
    k = _read_storage(tmp_path / "cv.yaml")["K"]
    fx, fy, cx, cy = map(float, lines[0][4:8])
    np.testing.assert_allclose([fx, fy, cx, cy], [k[0, 0], k[1, 1], k[0, 2] + 0.5, k[1, 2] + 0.5],
                               rtol=1e-10)
    assert float(lines[1][4]) == pytest.approx(fx * 12.1 / 12.0, rel=1e-3)


def test_json_camera_file_round_trips(tmp_path):
    per_image = {"b": {"x0": {"value": 0.1, "std": 0.0}, "c": {"value": 12.2, "std": 0.0}}}
    pose = {"X0": {"value": 1.0, "std": 0}, "Y0": {"value": 2.0, "std": 0},
            "Z0": {"value": 3.0, "std": 0}, "omega": {"value": 200.0, "std": 0},
            "phi": {"value": 10.0, "std": 0}, "kappa": {"value": -30.0, "std": 0}}
    results = write_results(tmp_path / "results.json", NARROW, per_image=per_image,
                            images={"b": pose}, max_incidence_deg=70.0)
    out = tmp_path / "camera.json"
    assert cli_main(["export", str(results), "--to", "json", "--out", str(out)]) == 0
    original, loaded = load_cameras(results), load_cameras(out)
    assert json.loads(out.read_text())["format"] == "fisheye-camera/1"
    assert loaded.max_incidence_deg == 70.0
    for image in ("a", "b"):
        a, b = original.for_image(image), loaded.for_image(image)
        assert (a.model, a.width_px, a.height_px, a.pixel_size_mm) == \
            (b.model, b.width_px, b.height_px, b.pixel_size_mm)
        np.testing.assert_array_equal(a.params, b.params)
    assert loaded.for_image("b").params[0] == 12.2
    np.testing.assert_allclose(loaded.exterior["b"], original.exterior["b"], atol=1e-15)
    view = PerspectiveView(200, 150, 60, view_rotation(10, 5, 0))
    np.testing.assert_array_equal(remap_tables(original.common, view).map_x,
                                  remap_tables(loaded.common, view).map_x)


def test_fitted_field_is_that_of_the_adjusted_points_on_the_sensor(tmp_path):
    # Camera frame = object frame (zero angles); points at 30 and 50 deg image onto the
    # sensor, the one at 70 deg falls beside it (r = 13.8 mm > 12 mm).
    alphas = np.radians([30.0, 50.0, 70.0])
    xyz = 2.0 * np.c_[np.sin(alphas), np.zeros(3), -np.cos(alphas)]
    points = {str(i): {a: {"value": float(v), "std": 0.0} for a, v in zip("XYZ", p)}
              for i, p in enumerate(xyz)}
    pose = {n: {"value": 0.0, "std": 0.0} for n in ("X0", "Y0", "Z0", "omega", "phi", "kappa")}
    results = write_results(tmp_path / "results.json", NARROW, points=points,
                            images={"a": pose})
    out = tmp_path / "cv.yaml"
    assert cli_main(["export", str(results), "--to", "opencv-fisheye", "--out", str(out)]) == 0
    assert _read_storage(out)["fov_deg"] == pytest.approx(100.0)


def test_colmap_falls_back_to_full_opencv_where_only_it_holds(tmp_path):
    # PINHOLE's decentering is beyond the fisheye model (0.03 px) but in the rational one.
    results = write_results(tmp_path / "results.json", PINHOLE)
    out = tmp_path / "cameras.txt"
    assert cli_main(["export", str(results), "--to", "colmap", "--out", str(out),
                     "--tolerance-px", "0.01"]) == 0
    line = next(ln.split() for ln in out.read_text().splitlines() if not ln.startswith("#"))
    assert line[1] == "FULL_OPENCV" and len(line) == 4 + 12
