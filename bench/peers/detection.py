"""Detection on one full-size rendered image: our detector (pipeline.detect) against what a user
gets from OpenCV alone, with centre errors against the renderer's exact disc centres.

- ours: markers, disc candidates, disc model fit, identification (pipeline.detect.detect);
- cv2.aruco alone: ArucoDetector with default parameters; the disc centre is where the
  marker's corner homography puts the disc (docs/conventions.md), as a user of the markers
  alone would estimate it;
- cv2.SimpleBlobDetector: bright blobs sized like the discs; its keypoint is the centre.

A detection counts as found when it lies within half a disc diameter of a true centre; the
others are false detections.
"""

import time
from pathlib import Path

import cv2
import numpy as np

from bench.peers.tables import markdown, num

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "synth_full.yaml"


def available():
    """None when the renderer and the detector can be imported, else the reason."""
    try:
        import pipeline.detect.detector  # noqa: F401
        import pipeline.synth  # noqa: F401
    except ImportError as err:
        return f"detector or renderer not available ({err})"
    return None


def rendered(index=0, config=CONFIG):
    """(RGB image, truth uv (N, 2), truth diameters px (N,), TargetsConfig) of image `index`."""
    from pipeline.synth import build_scene, load_synth_config, render_image, truth_observations

    scene = build_scene(load_synth_config(config))
    image = render_image(scene, index)
    truth = truth_observations(scene)
    pick = np.array([name == scene.stations[index].name for name in truth.images])
    diameters = np.array([float(d) for d in truth.extra["diameter_px"]])[pick]
    return image, truth.uv_px[pick], diameters, scene.config.targets


def ours(image, targets_cfg):
    from pipeline.config import TargetsConfig
    from pipeline.detect.detector import detect

    cfg = TargetsConfig(**{k: getattr(targets_cfg, k) for k in
                           ("dictionary", "dot_diameter_m", "marker_side", "marker_offset",
                            "polarity")})
    return detect(image, cfg).uv_px


def aruco_alone(image, targets_cfg):
    gray = np.ascontiguousarray(image[..., 1])
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, targets_cfg.dictionary))
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary,
                                              cv2.aruco.DetectorParameters()).detectMarkers(gray)
    half, off = targets_cfg.marker_side / 2, targets_cfg.marker_offset
    # Corners TL, TR, BR, BL in target-local units of d (v up); the disc centre is (0, 0).
    local = np.array([[-half, half - off], [half, half - off], [half, -half - off],
                      [-half, -half - off]], np.float32)
    centres = []
    for quad in corners:
        h = cv2.getPerspectiveTransform(local, quad.reshape(4, 2).astype(np.float32))
        centres.append(cv2.perspectiveTransform(np.zeros((1, 1, 2), np.float32), h)[0, 0])
    return np.array(centres, float).reshape(-1, 2)


def blob_detector(diameter_range_px):
    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor, p.blobColor = True, 255
    p.minThreshold, p.maxThreshold, p.thresholdStep = 20, 240, 10
    lo, hi = diameter_range_px
    p.filterByArea, p.minArea, p.maxArea = True, np.pi * (lo / 2) ** 2, np.pi * (hi / 2) ** 2
    p.filterByCircularity = False           # oblique discs are ellipses
    p.filterByInertia, p.minInertiaRatio = True, 0.12
    p.filterByConvexity, p.minConvexity = True, 0.8
    p.minDistBetweenBlobs = 2.0
    return cv2.SimpleBlobDetector_create(p)


def blobs(image, diameter_range_px):
    gray = np.ascontiguousarray(image[..., 1])
    points = blob_detector(diameter_range_px).detect(gray)
    return np.array([k.pt for k in points], float).reshape(-1, 2)


def centre_errors(found_uv, truth_uv, truth_diameter_px):
    """(found, false, RMS px, max px): detections within half a diameter of a true centre."""
    if len(found_uv) == 0:
        return 0, 0, float("nan"), float("nan")
    d = np.linalg.norm(found_uv[:, None] - truth_uv[None], axis=-1)
    nearest = d.argmin(1)
    dist = d[np.arange(len(found_uv)), nearest]
    hit = dist < truth_diameter_px[nearest] / 2
    n_found = len(np.unique(nearest[hit]))
    err = dist[hit]
    return (n_found, int((~hit).sum()), float(np.sqrt(np.mean(err**2))) if err.size else np.nan,
            float(err.max()) if err.size else np.nan)


def section(index=0, repeats=3):
    reason = available()
    headers = ("method", "s per image", "found / true", "false", "centre RMS px",
               "centre max px", "what it measures")
    if reason:
        return "\n\n".join(["## Detection: one full-size image", markdown(headers, [
            ["all", "-", "-", "-", "-", "-", reason]])]) + "\n"
    image, truth_uv, diameters, targets_cfg = rendered(index)
    size = (float(diameters.min()) * 0.7, float(diameters.max()) * 1.3)
    cases = (
        ("ours (pipeline.detect)", lambda: ours(image, targets_cfg),
         "disc model fit, coded and uncoded"),
        ("cv2.aruco alone", lambda: aruco_alone(image, targets_cfg),
         "marker corners -> disc by homography, coded only"),
        ("cv2.SimpleBlobDetector", lambda: blobs(image, size), "blob centroid"),
    )
    rows = []
    for name, call, what in cases:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            uv = call()
            times.append(time.perf_counter() - start)
        found, false, rms, worst = centre_errors(uv, truth_uv, diameters)
        rows.append([name, num(float(np.median(times))), f"{found} / {len(truth_uv)}", false,
                     num(rms), num(worst), what])
    h, w = image.shape[:2]
    return "\n\n".join([
        "## Detection: one full-size image",
        f"Image {index} of configs/synth_full.yaml ({w} x {h} px, 8-bit sRGB), rendered with "
        f"its exact disc centres; disc images {diameters.min():.1f}..{diameters.max():.1f} px. "
        "Time of the detection call only (median of 3), one thread.",
        markdown(headers, rows)]) + "\n"
