"""`fisheye export` into places it cannot write: one clear line, exit 2, nothing left behind,
and never its own input overwritten."""

import os

import pytest

from pipeline.cli import main as cli_main
from tests.use.scenes import write_results
from tests.use.test_export import NARROW


@pytest.fixture
def results(tmp_path):
    return write_results(tmp_path / "results.json", NARROW)


def unwritable_folder(tmp_path):
    """A folder this process cannot create files in (root ignores permission bits: procfs)."""
    if os.geteuid() == 0:
        return "/proc/self"
    folder = tmp_path / "locked"
    folder.mkdir(mode=0o555)
    return folder


def _export(results, fmt, out):
    return cli_main(["export", str(results), "--to", fmt, "--out", str(out)])


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize("fmt", ["opencv-fisheye", "json", "colmap"])
def test_unwritable_folder_is_a_clear_error(tmp_path, results, capsys, fmt):
    folder = unwritable_folder(tmp_path)
    assert _export(results, fmt, os.path.join(folder, "cam.yaml")) == 2
    line = _one_line(capsys)
    assert "not writable" in line and "Emitter" not in line and "OpenCV" not in line


@pytest.mark.parametrize("fmt", ["opencv-fisheye", "opencv", "json"])
def test_out_an_existing_folder_is_refused_and_leaves_no_temp_file(tmp_path, results, capsys,
                                                                   fmt):
    target = tmp_path / "exports"
    target.mkdir()
    assert _export(results, fmt, target) == 2
    assert "is a folder; give a file path" in _one_line(capsys)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["exports", "results.json"]


def test_out_its_own_input_is_refused_and_the_input_kept(tmp_path, results, capsys):
    before = results.read_bytes()
    assert _export(results, "json", results) == 2
    assert "is the input" in _one_line(capsys)
    assert results.read_bytes() == before
