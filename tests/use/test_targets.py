"""Target sheets are to scale at the chosen dpi and their markers read back with their ids."""

import re

import cv2
import numpy as np
import pytest
from PIL import Image

from pipeline.cli import main as cli_main

MM = 25.4


def _config(tmp_path, text):
    path = tmp_path / "config.yaml"
    path.write_text(text)
    return path


def _placements(out):
    rows = [line.split(",") for line in (out / "targets.csv").read_text().splitlines()[1:]]
    return [(r[0], int(r[1]), float(r[2]), float(r[3]), r[4] == "1") for r in rows]


def _measure_disc(gray, u, v, d_px, bright):
    """Diameter from the disc's area (anti-aliased edge pixels count by their grey level)."""
    r = int(d_px)  # the window spans the square (side 2 d) but not its surroundings
    patch = gray[v - r + 2:v + r - 1, u - r + 2:u + r - 1].astype(float) / 255.0
    area = patch.sum() if bright else (1.0 - patch).sum()
    return 2.0 * np.sqrt(area / np.pi)


def test_sheets_are_to_scale_and_markers_read_back(tmp_path):
    dpi, d_mm = 150.0, 10.0
    config = _config(tmp_path, f"targets:\n  dot_diameter_m: {d_mm / 1000}\n")
    out = tmp_path / "sheets"
    assert cli_main(["targets", str(config), "--out", str(out), "--dpi", str(dpi),
                     "--ids", "0-6,200,P1"]) == 0
    placements = _placements(out)
    assert [p[0] for p in placements] == ["0", "1", "2", "3", "4", "5", "6", "200", "P1"]
    assert [p[4] for p in placements] == [True] * 8 + [False]
    d_px = d_mm * dpi / MM
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_250)
    detector = cv2.aruco.ArucoDetector(dictionary)
    for page in sorted({p[1] for p in placements}):
        png = out / f"targets_p{page:02d}.png"
        image = Image.open(png)
        assert image.info["dpi"] == pytest.approx((dpi, dpi), abs=0.05)  # stored per metre
        assert image.size == (round(210 / MM * dpi), round(297 / MM * dpi))
        gray = np.asarray(image.convert("L"))
        on_page = [p for p in placements if p[1] == page]
        for target_id, _, x_mm, y_mm, _ in on_page:
            u, v = round(x_mm / MM * dpi - 0.5), round(y_mm / MM * dpi - 0.5)
            assert abs(_measure_disc(gray, u, v, d_px, True) - d_px) < 1.0, target_id
            # The black square is 2 d wide: its coverage along a row above the disc.
            half = int(d_px) + 5
            row = gray[v - round(0.75 * d_px), u - half:u + half + 1].astype(float) / 255.0
            assert abs((1.0 - row).sum() - 2 * d_px) < 1.0, target_id
        corners, found, _ = detector.detectMarkers(gray)
        assert found is not None
        assert sorted(str(i) for i in found.ravel()) == sorted(p[0] for p in on_page if p[4])
        # Marker side: 5 d.
        for quad in corners:
            side = np.linalg.norm(np.diff(quad[0], axis=0, append=quad[0][:1]), axis=1)
            assert np.abs(side - 5 * d_px).max() < 2.0
    pdf = (out / "targets.pdf").read_bytes()
    boxes = re.findall(rb"/MediaBox\s*\[\s*0 0 ([0-9.]+) ([0-9.]+)\s*\]", pdf)
    assert len(boxes) == 2
    for w, h in boxes:
        assert (float(w), float(h)) == pytest.approx((210 / MM * 72, 297 / MM * 72), abs=0.01)


def test_reference_ids_on_dark_dots(tmp_path):
    (tmp_path / "reference.csv").write_text("id,X,Y,Z\n3,0,0,0\n17,1,0,0\nA,0,1,0\n")
    config = _config(tmp_path, "targets:\n  dot_diameter_m: 0.015\n  polarity: dark\n"
                               "input:\n  reference: reference.csv\n")
    out = tmp_path / "sheets"
    assert cli_main(["targets", str(config), "--out", str(out), "--dpi", "100",
                     "--page", "A3"]) == 0
    placements = _placements(out)
    assert [p[0] for p in placements] == ["3", "17", "A"]
    gray = np.asarray(Image.open(out / "targets_p01.png").convert("L"))
    d_px = 15.0 * 100 / MM
    for _, _, x_mm, y_mm, _ in placements:
        u, v = round(x_mm / MM * 100 - 0.5), round(y_mm / MM * 100 - 0.5)
        assert abs(_measure_disc(gray, u, v, d_px, False) - d_px) < 1.0


def test_targets_too_big_for_the_page_are_refused(tmp_path, capsys):
    config = _config(tmp_path, "targets:\n  dot_diameter_m: 0.05\n")
    assert cli_main(["targets", str(config), "--out", str(tmp_path / "o")]) == 2
    assert "more than a A4 page holds" in capsys.readouterr().err


def test_unknown_dictionary_is_a_config_error(tmp_path, capsys):
    config = _config(tmp_path, "targets:\n  dictionary: DICT_9X9_1\n")
    assert cli_main(["targets", str(config), "--out", str(tmp_path / "o")]) == 2
    assert "not a cv2.aruco dictionary" in capsys.readouterr().err


def test_board_sheets_hold_40_targets_and_boards_csv_is_what_is_printed(tmp_path):
    from pipeline.boards.table import read_boards

    dpi = 200.0
    out = tmp_path / "boards"
    assert cli_main(["targets", str(_config(tmp_path, "targets: {}\n")), "--out", str(out),
                     "--dpi", str(dpi), "--board", "2"]) == 0
    layout = read_boards(out / "boards.csv")
    assert layout.names == ("B1", "B2")
    coded_ids = [p for p in layout.ids if p.isdigit()]
    assert len(set(coded_ids)) == len(coded_ids)  # no marker twice over the pages
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_250)
    detector = cv2.aruco.ArucoDetector(dictionary)
    d_mm = 8.0  # A4 at the default d = 20 mm would hold 6 targets: the sheet's d is smaller
    for k, name in enumerate(layout.names):
        ids, xyz = layout.of(name)
        assert len(ids) >= 40
        gray = np.asarray(Image.open(out / f"boards_p{k + 1:02d}.png").convert("L"))
        corners, found, _ = detector.detectMarkers(gray)
        assert sorted(str(i) for i in found.ravel()) == sorted(p for p in ids if p.isdigit())
        # boards.csv: board frame, origin at the page centre, y up, metres.
        for pid, (x, y, _) in zip(ids, xyz):
            u = round((x * 1000 + 105.0) / MM * dpi - 0.5)
            v = round((148.5 - y * 1000) / MM * dpi - 0.5)
            d_px = d_mm * dpi / MM
            assert abs(_measure_disc(gray, u, v, d_px, True) - d_px) < 1.0, pid
        # Every dot has a coded target within 3 grid pitches.
        coded = np.array([p.isdigit() for p in ids])
        gap = np.linalg.norm(xyz[~coded, None] - xyz[None, coded], axis=-1).min(1)
        assert gap.max() <= 3 * 3 * d_mm / 1000 * np.sqrt(2) + 1e-9
