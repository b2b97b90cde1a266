"""Using a calibration: rectification speed and accuracy on a synthetic block, export fits.

`python -m bench use` prints this section. Method: a `fisheye synth` block (the paper's lens
and room, one upward station, 1500 x 1000 px of 0.024 mm) is rectified into perspective views
with its truth camera; in each view the disc centroids (linearised intensities above the
black square's level) are compared with the pinhole projection of the reference points; the
ArUco markers are read in the views. Speed: tables and cv2.remap at the paper's 4500 x 3000 px.
"""

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from pipeline.camera import PAPER_LENS, Camera, object_to_camera, parameter_vector
from pipeline.cli import main as cli_main
from pipeline.io import read_reference
from pipeline.use.camera_file import load_cameras
from pipeline.use.export import fit_opencv, holds_up_to_deg
from pipeline.use.rectify import apply_tables, remap_tables
from pipeline.use.views import PanoramaView, PerspectiveView, view_rotation

PAPER = PAPER_LENS
DIRECTIONS = [(0.0, 0.0), (35.0, 0.0), (0.0, -35.0), (-30.0, 25.0)]


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _speed():
    camera = Camera("equisolid", 4500, 3000, 0.008, parameter_vector(PAPER))
    image = np.random.default_rng(0).integers(0, 255, (3000, 4500, 3), np.uint8)
    views = [("perspective 90 deg, 2000 x 2000",
              PerspectiveView(2000, 2000, 90.0, view_rotation(20, 10, 0))),
             ("equirectangular 360 x 90 deg, 6000 x 1500",
              PanoramaView("equirectangular", 6000, 1500, (-180, 180), (0, 90),
                           view_rotation(0, -90, 0)))]
    rows = []
    for name, view in views:
        start = time.perf_counter()
        tables = remap_tables(camera, view)
        built = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(3):
            apply_tables(image, tables, "linear")
        applied = (time.perf_counter() - start) / 3
        start = time.perf_counter()
        apply_tables(image, tables, "lanczos")
        lanczos = time.perf_counter() - start
        rows.append([name, f"{built:.2f}", f"{applied * 1000:.0f}", f"{lanczos * 1000:.0f}"])
    return _table(["view", "tables (s, once)", "remap linear (ms/image)",
                   "remap lanczos (ms/image)"], rows)


def _linear(gray8):
    s = gray8.astype(float) / 255.0
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def _disc_centroid(image, uv, d_px):
    r = int(np.ceil(0.95 * d_px))
    u0, v0 = int(round(uv[0])), int(round(uv[1]))
    patch = image[v0 - r:v0 + r + 1, u0 - r:u0 + r + 1]
    vs, us = np.mgrid[v0 - r:v0 + r + 1, u0 - r:u0 + r + 1]
    dist = np.hypot(us - uv[0], vs - uv[1])
    ring = patch[(dist > 0.7 * d_px) & (dist < 0.95 * d_px)]
    w = np.where(dist < 0.7 * d_px, np.clip(patch - np.median(ring), 0, None), 0.0)
    return np.array([(w * us).sum(), (w * vs).sum()]) / w.sum()


def _accuracy(tmp):
    config = tmp / "synth.yaml"
    config.write_text("camera: {width_px: 1500, height_px: 1000, pixel_size_mm: 0.024}\n"
                      "stations: {convergent: false}\nrender: {supersample: 4}\n")
    block = tmp / "block"
    cli_main(["synth", str(config), "--out", str(block)])
    cameras = load_cameras(block / "truth" / "camera.json")
    camera, exterior = cameras.common, cameras.exterior["img_00"]
    reference = read_reference(block / "reference.csv")
    points_cam = object_to_camera(reference.xyz_m, exterior)
    source = cv2.imread(str(block / "images" / "img_00.png"), cv2.IMREAD_GRAYSCALE)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_250))
    d_m, rows, all_errors = 0.020, [], []
    for az, el in DIRECTIONS:
        view = PerspectiveView(1200, 1200, 80.0, view_rotation(az, el, 0))
        rectified = apply_tables(source, remap_tables(camera, view), "cubic")
        uv, in_front = view.project(points_cam)
        depth = -(points_cam @ view.rotation)[:, 2]
        d_px = view.focal_px * d_m / np.where(in_front, depth, 1.0)
        _, seen = camera.project_px(points_cam)
        usable = in_front & seen & (d_px > 8) & np.all((uv > 2 * d_px[:, None]) & (
            uv < np.array([view.width_px, view.height_px]) - 2 * d_px[:, None]), axis=1)
        linear = _linear(rectified)
        errors = np.array([np.linalg.norm(_disc_centroid(linear, uv[i], d_px[i]) - uv[i])
                           for i in np.flatnonzero(usable)])
        all_errors.append(errors)
        _, ids, _ = detector.detectMarkers(rectified)
        expected = {pid for pid, ok in zip(reference.ids, usable) if ok and int(pid) < 250}
        read = set() if ids is None else {str(i) for i in ids.ravel()}
        rows.append([f"{az:g}, {el:g}", len(errors), f"{np.sqrt(np.mean(errors**2)):.3f}",
                     f"{errors.max():.3f}", f"{len(read & expected)} of {len(expected)}",
                     len(read - set(reference.ids))])
    errors = np.concatenate(all_errors)
    rows.append(["all", len(errors), f"{np.sqrt(np.mean(errors**2)):.3f}",
                 f"{errors.max():.3f}", "", ""])
    return _table(["view az, el (deg)", "targets", "centroid - pinhole rms (px)", "max (px)",
                   "markers read (coded in view)", "wrong ids"], rows)


def _exports():
    camera = Camera("equisolid", 4500, 3000, 0.008, parameter_vector(PAPER))
    rows = []
    for model in ("opencv-fisheye", "opencv-rational"):
        for field in (40.0, 60.0, 75.0, 85.0, 89.0):
            start = time.perf_counter()
            fit = fit_opencv(camera, model, field)
            rows.append([model, f"{field:g}", f"{fit.fit_rms_px:.4f}", f"{fit.fit_max_px:.4f}",
                         f"{time.perf_counter() - start:.2f}"])
    limits = [f"{m}: {holds_up_to_deg(camera, m, 0.1, 89.9):.1f} deg"
              for m in ("opencv-fisheye", "opencv-rational")]
    return _table(["model", "field (deg)", "fit rms (px)", "fit max (px)", "time (s)"], rows), \
        limits


def main() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        accuracy = _accuracy(Path(tmp))
    exports, limits = _exports()
    return "\n\n".join([
        "## Using a calibration: rectification and exports",
        "Perspective views (80 deg, 1200 x 1200 px, cubic) of a synthetic upward image "
        "(1500 x 1000 px, paper lens and room, truth camera): disc centroids against the "
        "pinhole projection of the reference points, and ArUco markers read in the views.",
        accuracy,
        "Speed at 4500 x 3000 px (RGB uint8): tables built once per camera with the forward "
        "model, then cv2.remap per image.",
        _speed(),
        "OpenCV fits to the paper's lens (4500 x 3000 px, 8 um, no B and C terms), over the "
        "sensor rays up to the given incidence. Holds within 0.1 px up to: "
        + "; ".join(limits) + ".",
        exports,
    ]) + "\n"
