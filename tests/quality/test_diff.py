"""Projection difference: zero for a calibration with itself, the rotation between frames
recovered, agreement with a direct ray-grid comparison, image sizes of one sensor, exports."""

import dataclasses
import json

import numpy as np
import pytest

from bench.uncertainty_mc import direct_ray_grid_rms, pose_rotation
from pipeline import results as results_file
from pipeline.camera import Camera, incidence_angle
from pipeline.cli import main as cli_main
from pipeline.orient.geometry import rotation_from_vector
from pipeline.quality.diff import projection_diff
from pipeline.use.camera_file import load_cameras


def _camera(run_dir, name="results.json"):
    return load_cameras(run_dir / name).common


def test_self_diff_is_zero(run_dir, tmp_path):
    assert cli_main(["diff", str(run_dir / "results.json"), str(run_dir / "results.json"),
                     "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "diff.json").read_text())
    assert summary["rms_px"] < 1e-9 and summary["max_px"] < 1e-9
    assert summary["rotation_deg"] < 1e-6
    assert set(summary) >= {"rms_px", "max_px", "max_incidence_deg", "rotation_deg"}
    header = (tmp_path / "diff.csv").read_text().splitlines()[0]
    assert header == "u,v,diff_px"


class Rotated:
    """A camera whose frame is turned by R against the wrapped one's."""

    def __init__(self, camera, rotation):
        self.camera, self.rotation = camera, rotation
        self.width_px, self.height_px = camera.width_px, camera.height_px

    def project_px(self, points):
        return self.camera.project_px(points @ self.rotation)

    def unproject_px(self, uv):
        rays, ok = self.camera.unproject_px(uv)
        return rays @ self.rotation.T, ok


def test_rotation_between_frames_is_removed(run_dir):
    camera = _camera(run_dir)
    turn = rotation_from_vector(np.radians([0.3, -0.2, 0.5]))
    dmap = projection_diff(camera, Rotated(camera, turn), 90.0, 30)
    assert dmap.max_px < 1e-6
    assert dmap.rotation_deg == pytest.approx(np.degrees(np.linalg.norm(
        np.radians([0.3, -0.2, 0.5]))), rel=1e-6)


def test_binned_copy_of_the_sensor_is_the_same_camera(run_dir):
    camera = _camera(run_dir)
    half = dataclasses.replace(camera, width_px=camera.width_px // 2,
                               height_px=camera.height_px // 2,
                               pixel_size_mm=2 * camera.pixel_size_mm)
    dmap = projection_diff(camera, half, 90.0, 30)
    assert dmap.pixel_scale == 0.5 and dmap.max_px < 1e-6


def test_models_differ_as_a_direct_ray_grid_comparison(run_dir):
    a, b = load_cameras(run_dir / "results.json"), load_cameras(run_dir / "equidistant.json")
    dmap = projection_diff(a.common, b.common, 90.0, 50)
    # Direct: a polar ray grid, frames related by the two adjustments' own poses.
    rotation = pose_rotation(a, b)
    direct = direct_ray_grid_rms(a.common, b.common, rotation, 90.0)
    assert dmap.rms_px > 0.02
    assert dmap.rms_px == pytest.approx(direct, rel=0.10)
    turn = np.degrees(np.arccos((np.trace(rotation) - 1) / 2))
    assert dmap.rotation_deg == pytest.approx(turn, abs=0.002)


def test_export_read_back(run_dir, tmp_path):
    cv = tmp_path / "cv.yaml"
    assert cli_main(["export", str(run_dir / "results.json"), "--to", "opencv-fisheye",
                     "--out", str(cv), "--max-incidence-deg", "80"]) == 0
    assert cli_main(["diff", str(run_dir / "results.json"), str(cv), "--out",
                     str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "diff.json").read_text())
    import cv2

    storage = cv2.FileStorage(str(cv), cv2.FILE_STORAGE_READ)
    fit_rms = storage.getNode("fit_rms_px").real()
    storage.release()
    assert summary["max_incidence_deg"] <= 80.0 + 1e-9
    assert summary["rms_px"] == pytest.approx(fit_rms, rel=0.25)


def test_colmap_export_read_back(run_dir, tmp_path):
    cameras = tmp_path / "cameras.txt"
    assert cli_main(["export", str(run_dir / "results.json"), "--to", "colmap",
                     "--out", str(cameras), "--max-incidence-deg", "80"]) == 0
    fit_rms = float(cameras.read_text().split("fit rms ")[1].split()[0])
    assert cli_main(["diff", str(run_dir / "results.json"), str(cameras), "--out",
                     str(tmp_path), "--max-incidence-deg", "80"]) == 0
    summary = json.loads((tmp_path / "diff.json").read_text())
    assert summary["rms_px"] == pytest.approx(fit_rms, rel=0.25)


def test_different_sensors_exit_2(run_dir, tmp_path, capsys):
    results = json.loads((run_dir / "results.json").read_text())
    results["camera"]["height_px"] = 4500
    (tmp_path / "square.json").write_text(json.dumps(results))
    assert cli_main(["diff", str(run_dir / "results.json"), str(tmp_path / "square.json"),
                     "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not one sensor" in err and len(err.splitlines()) == 1


def test_missing_file_exit_2(run_dir, tmp_path, capsys):
    assert cli_main(["diff", str(run_dir / "results.json"), str(tmp_path / "none.json")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_grid_rays_cover_the_field(run_dir):
    camera = results_file.read(run_dir / "results.json").camera_model()
    assert isinstance(camera, Camera)
    dmap = projection_diff(camera, camera, 94.0, 30)
    assert np.degrees(incidence_angle(dmap.grid.rays)).max() > 90.0
