"""Rectified views are geometrically right: straight edges stay straight, points land where
the virtual camera projects them, and the command writes images with their view files."""

import json

import cv2
import numpy as np
import pytest

from pipeline.camera import parameter_vector, project_object, rotation_matrix
from pipeline.cli import main as cli_main
from pipeline.use.camera_file import load_cameras
from pipeline.use.rectify import apply_tables, remap_tables
from pipeline.use.views import PanoramaView, PerspectiveView, view_rotation
from tests.use.scenes import (
    blob_image,
    centroids,
    edge_crossings,
    edge_image,
    fisheye_camera,
    write_results,
)

CAMERA = fisheye_camera()


def _line_residuals(image):
    rows, cols = edge_crossings(image, 0.5)
    design = np.c_[rows, np.ones_like(rows)]
    coef, *_ = np.linalg.lstsq(design, cols, rcond=None)
    return cols - design @ coef


@pytest.mark.parametrize("azimuth, elevation, roll, fov", [(0, 0, 0, 90), (25, 5, 10, 70),
                                                           (40, -10, -20, 60)])
def test_perspective_view_shows_a_room_edge_straight(azimuth, elevation, roll, fov):
    # A tilted room corner, 1 m in front: curved in the fisheye image, straight in any pinhole.
    edge = edge_image(CAMERA, np.array([0.5, -0.3, -1.0]), np.array([0.2, 1.0, 0.1]))
    view = PerspectiveView(400, 400, fov, view_rotation(azimuth, elevation, roll))
    residual = _line_residuals(apply_tables(edge, remap_tables(CAMERA, view)))
    assert len(residual) > 300
    assert np.sqrt(np.mean(residual**2)) < 0.05
    assert np.abs(residual).max() < 0.1
    # The same edge through a model without the paper's radial terms is visibly bent.
    plain = type(CAMERA)(CAMERA.model, CAMERA.width_px, CAMERA.height_px, CAMERA.pixel_size_mm,
                         parameter_vector(c=CAMERA.params[0], x0=CAMERA.params[1]))
    assert np.abs(_line_residuals(apply_tables(edge, remap_tables(plain, view)))).max() > 0.2


VIEWS = {
    "perspective": PerspectiveView(400, 300, 80, view_rotation(20, 10, 5)),
    "cylindrical": PanoramaView("cylindrical", 500, 300, (-90, 90), (-50, 50), np.eye(3)),
    "equirectangular": PanoramaView("equirectangular", 500, 300, (-80, 80), (-60, 60),
                                    view_rotation(10, -5, 0)),
}


def _targets_in(view):
    """3D points (camera frame, 2-4 m away) on a grid over the view, and their view pixels."""
    u, v = np.meshgrid(np.linspace(30, view.width_px - 30, 7),
                       np.linspace(30, view.height_px - 30, 5))
    uv = np.c_[u.ravel(), v.ravel()] + 0.37
    distance = np.linspace(2.0, 4.0, len(uv))[:, None]
    points = view.rays(uv) * distance
    _, seen = CAMERA.project_px(points)
    return points[seen]


def _pinhole_projection(view, points_cam):
    """cv2.projectPoints with the view's K and R: OpenCV frame = (x, -y, -z) of our view frame."""
    flip = np.diag([1.0, -1.0, -1.0])
    r_cv = flip @ view.rotation.T  # camera frame (ours) -> view frame (OpenCV)
    rvec, _ = cv2.Rodrigues(r_cv)
    uv, _ = cv2.projectPoints(points_cam.reshape(-1, 1, 3), rvec, np.zeros(3), view.K, None)
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("kind", list(VIEWS))
def test_each_target_appears_where_the_view_projects_it(kind):
    view = VIEWS[kind]
    points = _targets_in(view)
    expected = _pinhole_projection(view, points) if kind == "perspective" else \
        view.project(points)[0]
    assert len(points) >= 30
    image = blob_image(CAMERA, view, expected, sigma_px=1.5)
    found = centroids(apply_tables(image, remap_tables(CAMERA, view)), expected, 9)
    error = np.linalg.norm(found - expected, axis=1)
    assert error.max() < 0.1
    # A principal point off by one pixel moves the targets by about that much: the check bites.
    shift = np.r_[0.0, CAMERA.pixel_size_mm, np.zeros(8)]
    shifted = type(CAMERA)(CAMERA.model, CAMERA.width_px, CAMERA.height_px,
                           CAMERA.pixel_size_mm, CAMERA.params + shift)
    moved = centroids(apply_tables(image, remap_tables(shifted, view)), expected, 9)
    assert np.linalg.norm(moved - expected, axis=1).min() > 0.5


def test_views_invert_their_rays():
    for view in VIEWS.values():
        uv = np.c_[np.linspace(0, view.width_px - 1, 50), np.linspace(0, view.height_px - 1, 50)]
        back, valid = view.project(view.rays(uv))
        assert valid.all()
        np.testing.assert_allclose(back, uv, atol=1e-9)


def test_view_rotation_points_the_axis_where_asked():
    axis = view_rotation(30.0, 20.0, 45.0) @ [0.0, 0.0, -1.0]
    az, el = np.radians([30.0, 20.0])
    np.testing.assert_allclose(axis, [np.sin(az) * np.cos(el), np.sin(el),
                                      -np.cos(az) * np.cos(el)], atol=1e-15)


def test_rectify_command_writes_views_with_their_pinhole(tmp_path):
    results = write_results(tmp_path / "results.json", CAMERA,
                            per_image={"b": {"x0": {"value": -0.1411 + 0.05, "std": 0.0}}},
                            images={"a": {"X0": {"value": 1.0}, "Y0": {"value": 2.0},
                                          "Z0": {"value": 1.5}, "omega": {"value": 200.0},
                                          "phi": {"value": 0.0}, "kappa": {"value": 0.0}}})
    frames = tmp_path / "images"
    frames.mkdir()
    edge = edge_image(CAMERA, np.array([0.5, -0.3, -1.0]), np.array([0.2, 1.0, 0.1]))
    for name in ("a", "b"):
        cv2.imwrite(str(frames / f"{name}.png"), np.round(edge * 255).astype(np.uint8))
    (frames / "notes.txt").write_text("not an image")
    out = tmp_path / "views"
    code = cli_main(["rectify", str(results), str(frames), "--view", "perspective",
                     "--direction", "20", "0", "--fov", "60", "--size", "320", "240",
                     "--transparent", "--jobs", "2", "--out", str(out)])
    assert code == 0
    image = cv2.imread(str(out / "a_perspective.png"), cv2.IMREAD_UNCHANGED)
    assert image.shape == (240, 320, 4) and image[..., 3].min() == 255
    info = json.loads((out / "a_perspective.json").read_text())
    f = 160.0 / np.tan(np.radians(30.0))
    np.testing.assert_allclose(info["K"], [[f, 0, 159.5], [0, f, 119.5], [0, 0, 1]])
    # The view of a zenith camera turned 20 deg to the right: omega stays 200 gon.
    assert info["images"]["a"]["omega"] == pytest.approx(200.0)
    assert info["images"]["a"]["phi"] == pytest.approx(-20.0 / 0.9)
    virtual = load_cameras(out / "a_perspective.json")
    assert virtual.common.model == "perspective"
    assert virtual.common.params[0] / virtual.common.pixel_size_mm == pytest.approx(f)
    # The virtual camera with its exterior images object points where the view shows them.
    view = PerspectiveView(320, 240, 60.0, view_rotation(20.0, 0.0, 0.0))
    image_pose = np.r_[1.0, 2.0, 1.5, np.pi, 0.0, 0.0]
    points = image_pose[:3] + view.rays(np.array([[10.0, 20.0], [300.0, 200.0], [160, 5]])) \
        @ rotation_matrix(image_pose[3:]).T * 2.5  # rays of the view, in object space
    xy, ok = project_object("perspective", points, virtual.exterior["a"], virtual.common.params)
    np.testing.assert_allclose(virtual.common.mm_to_px(xy),
                               [[10.0, 20.0], [300.0, 200.0], [160, 5]], atol=1e-6)
    # Image b has its own principal point: its view differs from a's.
    other = cv2.imread(str(out / "b_perspective.png"), cv2.IMREAD_UNCHANGED)
    assert np.abs(other[..., 0].astype(int) - image[..., 0]).max() > 20


def test_rectify_command_reports_images_it_cannot_use(tmp_path, capsys):
    results = write_results(tmp_path / "results.json", CAMERA)
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 150), np.uint8))
    code = cli_main(["rectify", str(results), str(small), "--view", "equirectangular",
                     "--out", str(tmp_path / "out")])
    assert code == 2
    assert "150 x 100 px, but the camera is 720 x 480 px" in capsys.readouterr().err


def test_panorama_defaults_keep_the_axis_resolution(tmp_path):
    results = write_results(tmp_path / "results.json", CAMERA)
    image = tmp_path / "x.jpg"
    cv2.imwrite(str(image), np.full((480, 720, 3), 128, np.uint8))
    assert cli_main(["rectify", str(results), str(image), "--view", "cylindrical",
                     "--azimuth-range", "-150", "150", "--transparent",
                     "--out", str(tmp_path / "o")]) == 0
    pano = cv2.imread(str(tmp_path / "o" / "x_cylindrical.png"), cv2.IMREAD_UNCHANGED)
    px_per_deg = CAMERA.params[0] / CAMERA.pixel_size_mm * np.pi / 180
    assert pano.shape[1] == round(300 * px_per_deg)
    # Rays imaged above or below the 24 mm high sensor (azimuth beyond ~100 deg): transparent.
    assert pano[..., 3].min() == 0 and pano[..., 3].max() == 255


def test_cylindrical_view_keeps_lines_along_its_axis_vertical():
    # A room corner parallel to the panorama's axis (camera +y) at azimuth 40 deg.
    point = np.array([np.sin(np.radians(40.0)), 0.0, -np.cos(np.radians(40.0))])
    edge = edge_image(CAMERA, point, np.array([0.0, 1.0, 0.0]))
    view = PanoramaView("cylindrical", 500, 300, (-90, 90), (-50, 50), np.eye(3))
    rows, cols = edge_crossings(apply_tables(edge, remap_tables(CAMERA, view)), 0.5)
    assert len(rows) > 250
    expected_u = (40.0 + 90.0) / 180.0 * 500 - 0.5
    assert np.abs(cols - expected_u).max() < 0.05
