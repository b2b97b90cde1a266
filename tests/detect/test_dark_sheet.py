"""Dark sheets printed by `fisheye targets` (black discs on white paper, ordinary ArUco
markers), photographed at a tilt: markers are read whatever the polarity of the discs, so
the coded dots are identified without input.approximate."""

import cv2
import numpy as np
import pytest
from PIL import Image

from pipeline.cli import main as cli_main
from pipeline.config import TargetsConfig
from pipeline.detect.detector import detect
from pipeline.detect.imageio import linear_to_srgb8, srgb_to_linear

MM = 25.4
DPI = 160.0
SUPER = 4  # the page is warped at 4x the camera's resolution, then averaged down


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dark_sheet")
    (tmp / "config.yaml").write_text("targets:\n  dot_diameter_m: 0.012\n  polarity: dark\n")
    assert cli_main(["targets", str(tmp / "config.yaml"), "--out", str(tmp / "out"),
                     "--dpi", str(DPI), "--ids", "0-3"]) == 0
    page = np.asarray(Image.open(tmp / "out" / "targets_p01.png").convert("L"))
    rows = [r.split(",") for r in (tmp / "out" / "targets.csv").read_text().splitlines()[1:]]
    centres = np.array([[float(r[2]), float(r[3])] for r in rows]) / MM * DPI - 0.5
    return srgb_to_linear(page / 255.0), centres, [int(r[0]) for r in rows]


def photograph(page, homography, size_hw, rng, light=(0.35, 1.0)):
    """The page seen through `homography` (page px -> camera px at SUPER x), light falling
    off across the view, lens blur, noise, 8-bit sRGB and JPEG quality 70."""
    h, w = size_hw
    scale = np.diag([SUPER, SUPER, 1.0])
    big = cv2.warpPerspective(page.astype(np.float32), scale @ homography, (w * SUPER, h * SUPER),
                              flags=cv2.INTER_LINEAR, borderValue=0.15)
    img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    img *= np.linspace(light[0], light[1], w, dtype=np.float32)[None, :]
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    img = np.clip(img + rng.normal(0.0, 0.004, img.shape), 0, 1)
    ok, buf = cv2.imencode(".jpg", linear_to_srgb8(img), [cv2.IMWRITE_JPEG_QUALITY, 70])
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


def to_camera(homography, page_px):
    """Page px -> camera px (pixel centres: page p maps to SUPER-grid, then averaged)."""
    p = np.c_[page_px + 0.5, np.ones(len(page_px))] @ (np.diag([SUPER, SUPER, 1.0])
                                                        @ homography).T
    return (p[:, :2] / p[:, 2:]) / SUPER - 0.5


@pytest.mark.parametrize("tilt", [0.0, 0.25])
def test_dark_sheet_markers_identify_their_dots(sheet, tilt):
    page, centres, ids = sheet
    rng = np.random.default_rng(3)
    # Page (1323 x 1871 px) to a 520 x 700 camera view: scale ~0.36, a rotation and a
    # projective tilt that foreshortens the far side.
    a = np.deg2rad(8.0)
    h = np.array([[0.36 * np.cos(a), -0.36 * np.sin(a), 70.0],
                  [0.36 * np.sin(a), 0.36 * np.cos(a), 20.0],
                  [tilt * 1e-4, 0.0, 1.0]])
    img = photograph(page, h, (700, 520), rng)
    det = detect(img, TargetsConfig(polarity="dark"))
    truth = to_camera(h, centres)
    assert sorted(m.marker_id for m in det.markers) == sorted(ids)
    by_id = {d.marker_id: d for d in det.accepted if d.marker_id is not None}
    assert sorted(by_id) == sorted(ids)
    for target_id, uv in zip(ids, truth):
        assert np.hypot(*(by_id[target_id].uv_px - uv)) < 0.1, target_id
