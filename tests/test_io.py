"""CSV readers: spreadsheet byte order marks, wrong encodings and broken rows."""

import json
import os

import pytest

from pipeline import io
from pipeline.errors import InputError


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "obs.csv"
    path.write_bytes("\ufeffimage,id,u,v\na,1,10.5,20\n".encode())
    obs = io.read_observations(path)
    assert obs.ids == ("1",) and obs.uv_px.tolist() == [[10.5, 20.0]]


def test_non_utf8_file_is_an_input_error(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(b"id,X,Y,Z\n\xff\xfe,1,2,3\n")
    with pytest.raises(InputError, match="not UTF-8"):
        io.read_reference(path)


@pytest.mark.parametrize("row, message", [
    ("a,1,x,2", "column u is not a number"),
    ("a,1,nan,2", "column u is not finite"),
    ("a,1,1,2,-1,1", "must be positive"),
])
def test_bad_rows_name_file_line_and_column(tmp_path, row, message):
    path = tmp_path / "obs.csv"
    path.write_text(f"image,id,u,v,su,sv\n{row}\n", encoding="utf-8")
    with pytest.raises(InputError, match=f"obs.csv:2: .*{message}"):
        io.read_observations(path)


def test_files_are_written_readable_by_others(tmp_path):
    target = tmp_path / "r.json"
    io.write_json(target, {"a": 1})
    assert target.stat().st_mode & 0o044 == 0o044


def test_atomic_write_removes_temp_files_of_dead_writers_only(tmp_path):
    import subprocess
    import sys

    from pipeline.io import temp_prefix, write_json

    target = tmp_path / "results.json"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead_pid = int(dead.stdout)  # exited: its temp file is a leftover of a killed run
    stale = tmp_path / (temp_prefix(target, dead_pid) + "abc123")
    live = tmp_path / (temp_prefix(target, os.getppid()) + "def456")  # a live writer's
    other = tmp_path / ".report.html.tmp-otherhost-1-xyz"
    for path in (stale, live, other):
        path.write_text("half", encoding="utf-8")
    write_json(target, {"a": 1})
    assert not stale.exists() and live.exists() and other.exists()
    assert json.loads(target.read_text(encoding="utf-8")) == {"a": 1}
