"""`fisheye synth` with a `charuco:` section, as a user runs it."""

from pipeline import config, io
from tests.cli.runner import fisheye


def test_synth_charuco_writes_a_block_that_run_config_accepts(tmp_path):
    (tmp_path / "synth.yaml").write_text(
        "camera: {width_px: 300, height_px: 200, pixel_size_mm: 0.12}\n"
        "charuco: {views: 2, board: {squares_x: 5, squares_y: 4, square_m: 0.1, "
        "marker_m: 0.07}}\n"
        "render: {supersample: 2, noise: false}\n", encoding="utf-8")
    proc = fisheye("synth", tmp_path / "synth.yaml", "--out", tmp_path / "block")
    assert proc.returncode == 0, proc.stderr
    block = tmp_path / "block"
    assert sorted(p.name for p in (block / "images").iterdir()) == ["view_00.png", "view_01.png"]
    run = config.load(block / "config.yaml")
    assert run.targets.charuco.squares_x == 5 and run.targets.charuco.marker_m == 0.07
    truth = io.read_observations(block / "truth" / "observations.csv")
    assert set(truth.ids) <= {f"c{n}" for n in range(12)} and len(truth) > 0


def test_synth_charuco_bad_board_names_the_key(tmp_path):
    (tmp_path / "synth.yaml").write_text(
        "charuco: {board: {square_m: 0.05, marker_m: 0.06}}\n", encoding="utf-8")
    proc = fisheye("synth", tmp_path / "synth.yaml", "--out", tmp_path / "block")
    assert proc.returncode == 2
    assert "charuco.board.marker_m: 0.06 m must be smaller than square_m" in proc.stderr
