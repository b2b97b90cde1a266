"""CSV readers: spreadsheet byte order marks, wrong encodings and broken rows."""

import json
import os

import numpy as np
import pytest

from pipeline import atomic, csv_table, io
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


@pytest.mark.parametrize("body, message", [
    ("a,1,1,2\n\na,2,3,4\nb,1,5,\n", "obs.csv:5: column v is empty"),
    ("a,1,1,2\na,2,3,4\na,1,5,6\n", "obs.csv:4: duplicate observation of '1' in 'a'"),
    ("a,1,1,2\n,2,3,4\n", "obs.csv:3: empty image or id"),
    ("a,1,1,2\nb,2,3\n", "obs.csv:3: column v is empty"),
])
def test_bulk_reader_names_the_line_of_a_later_row(tmp_path, body, message):
    path = tmp_path / "obs.csv"
    path.write_text("image,id,u,v\n" + body, encoding="utf-8")
    with pytest.raises(InputError, match=message):
        io.read_observations(path)


@pytest.mark.parametrize("body, message", [
    ("A,1,2,3\nB,1,2,x\n", "ref.csv:3: column Z is not a number \\('x'\\)"),
    ("A,1,2,3\nA,1,2,4\n", "ref.csv:3: duplicate id 'A'"),
    ("A,1,2,3,,,,tie\nB,1,2,4,,,,pole\n", "ref.csv:3: role 'pole' is not one of"),
    ("A,1,2,3,0.1,0.1,0,check\n", "ref.csv:2: standard deviation sZ must be positive"),
])
def test_reference_errors_name_file_line_and_column(tmp_path, body, message):
    path = tmp_path / "ref.csv"
    path.write_text("id,X,Y,Z,sX,sY,sZ,role\n" + body, encoding="utf-8")
    with pytest.raises(InputError, match=message):
        io.read_reference(path)


def test_bulk_reader_round_trip_keeps_values_and_extra_columns(tmp_path):
    path = tmp_path / "obs.csv"
    path.write_text("image,id,u,v,su,sv,note\na, 1 ,10.25,-3e2,,0.5,x\nb,2,1,2,0.1,0.2,\n",
                    encoding="utf-8")
    obs = io.read_observations(path)
    assert obs.images == ("a", "b") and obs.ids == ("1", "2")
    assert obs.uv_px.tolist() == [[10.25, -300.0], [1.0, 2.0]]
    assert obs.sigma_px[0, 1] == 0.5 and obs.sigma_px[1].tolist() == [0.1, 0.2]
    assert obs.sigma_px[0, 0] != obs.sigma_px[0, 0]  # NaN: not given
    assert obs.extra == {"note": ["x", ""]}


def test_points_csv_leaves_the_std_of_a_fixed_point_empty(tmp_path):
    io.write_points(tmp_path / "points.csv", ("A", "B"), [[1.5, 2.0, -3.25], [0.1, 0.2, 0.3]],
                    [[0.0, 0.0, 0.0], [0.002, 0.003, 0.004]], ("control", "tie"))
    ref = io.read_reference(tmp_path / "points.csv")
    assert ref.ids == ("A", "B") and ref.roles == ("control", "tie")
    assert ref.xyz_m.tolist() == [[1.5, 2.0, -3.25], [0.1, 0.2, 0.3]]
    assert np.isnan(ref.sigma_m[0]).all() and ref.sigma_m[1].tolist() == [0.002, 0.003, 0.004]


def test_atomic_write_removes_temp_files_of_dead_writers_only(tmp_path):
    import subprocess
    import sys

    from pipeline.atomic import temp_prefix
    from pipeline.io import write_json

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


@pytest.mark.parametrize("text", [
    "image,id,u,v\na,1,10.5,20\n",
    "image,id,u,v\r\na,1,10.5,20\r\n\r\nb, 2 , 1e3 ,-4\r\n",
    "\n\nimage,id,u,v,note\n\na,1,1,2,x\n\n\nb,2,3,4,\n",
    "image,id,u,v",
    "image , id,u,v\n  ,1,2,3\n",
    "image,id,u,v,\na,1,2,3,\nb,2,4,5,",                # a trailing comma, no last newline
])
def test_plain_split_is_the_csv_modules(text):
    # The split without the csv module is a shortcut for the files it accepts: same table.
    plain = csv_table.split_plain(text)
    assert plain is not None and plain == csv_table.split_csv("f.csv", text)


@pytest.mark.parametrize("text", [
    'image,id,u,v\na,"1,2",10.5,20\n',        # a quoted field with a comma
    "image,id,u,v\ra,1,10.5,20\r",              # old Mac line ends
    "image,id,u,v\na,1,10.5\nb,2,1,2,3\n",      # short and long rows
])
def test_files_the_plain_split_refuses_go_through_the_csv_module(text):
    assert csv_table.split_plain(text) is None
    header, columns = csv_table.split_csv("f.csv", text)
    assert header == ["image", "id", "u", "v"] and all(len(c) == len(columns[0]) for c in columns)


def test_quoted_names_with_commas_are_not_taken_for_duplicates(tmp_path):
    # joined "a,b" + "c" and "a" + "b,c" are both "a,b,c": the tuples decide
    path = tmp_path / "obs.csv"
    path.write_text('image,id,u,v\n"a,b",c,1,2\na,"b,c",3,4\nb,"x,y",5,6\n', encoding="utf-8")
    obs = io.read_observations(path)
    assert obs.images == ("a,b", "a", "b") and obs.ids == ("c", "b,c", "x,y")
    assert obs.uv_px.tolist() == [[1, 2], [3, 4], [5, 6]]
    path.write_text('image,id,u,v\n"a,b",c,1,2\n"a,b",c,3,4\n', encoding="utf-8")
    with pytest.raises(InputError, match="obs.csv:3: duplicate observation of 'c' in 'a,b'"):
        io.read_observations(path)


def test_windows_line_ends_read_like_unix_ones(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(b"id,X,Y,Z,sX,sY,sZ,role\r\nA,1,2,3,,,,tie\r\nB,4,5,6,0.1,0.1,0.1,\r\n")
    ref = io.read_reference(path)
    assert ref.ids == ("A", "B") and ref.roles == ("tie", "control")
    assert ref.xyz_m.tolist() == [[1, 2, 3], [4, 5, 6]] and ref.sigma_m[1].tolist() == [0.1] * 3
    path.write_bytes(b"id,X,Y,Z\r\nA,1,2,3\r\nB,4,5,\r\n")
    with pytest.raises(InputError, match="ref.csv:3: column Z is empty"):
        io.read_reference(path)


def test_non_utf8_byte_is_named_by_its_place_in_the_file(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(b"id,X,Y,Z\n" + b"A,1,2,3\n" * 2000 + b"\xff,1,2,3\n")
    with pytest.raises(InputError, match=f"ref.csv: not UTF-8 text \\(byte {9 + 8 * 2000}\\)"):
        io.read_reference(path)


def test_points_csv_is_the_csv_modules_text_for_ids_that_need_quotes(tmp_path):
    import csv

    ids, roles = ("a,b", 'q"x', "plain"), ("tie", "check", "control")
    xyz, std = [[1.5, 2.0, -3.25], [0.1, 0.2, 1e-20], [4.0, 5.0, 6.0]], [[0.0] * 3, [1e-3] * 3,
                                                                        [2e-3, 0.0, 3e-3]]
    for names in (ids, ("A", "B", "C")):  # quoted through the csv module; plain by one join
        io.write_points(tmp_path / "points.csv", names, xyz, std, roles)
        with open(tmp_path / "expected.csv", "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(io.POINT_COLUMNS)
            writer.writerows([n, *p, *(s if s > 0 else None for s in e), r]
                             for n, p, e, r in zip(names, xyz, std, roles))
        assert (tmp_path / "points.csv").read_text(encoding="utf-8") \
            == (tmp_path / "expected.csv").read_text(encoding="utf-8")
        assert io.read_reference(tmp_path / "points.csv").ids == names


def test_temp_files_carry_the_hosts_name():
    import socket

    assert atomic.hostname() == socket.gethostname()
