"""boards.csv: the layout table and its errors."""

import numpy as np
import pytest

from pipeline.boards.table import BoardLayout, read_boards, write_boards
from pipeline.errors import InputError


def _write(tmp_path, text):
    path = tmp_path / "boards.csv"
    path.write_text(text)
    return path


def test_reads_boards_with_and_without_z(tmp_path):
    path = _write(tmp_path, "board,id,x,y,z\nA,1,0,0,0\nA,2,0.1,0,\nA,3,0,0.1,0.001\n"
                            "B,4,0,0,0\nB,5,0.2,0,0\nB,6,0,0.2,0\n")
    layout = read_boards(path)
    assert layout.names == ("A", "B")
    assert layout.ids == ("1", "2", "3", "4", "5", "6")
    assert layout.xyz_m[1].tolist() == [0.1, 0.0, 0.0]
    assert layout.xyz_m[2, 2] == 0.001
    assert layout.board_code().tolist() == [0, 0, 0, 1, 1, 1]
    flat = read_boards(_write(tmp_path, "board,id,x,y\nA,1,0,0\nA,2,1,0\nA,3,0,1\n"))
    assert (flat.xyz_m[:, 2] == 0).all()


def test_round_trip(tmp_path):
    layout = BoardLayout.from_rows(["P1"] * 3, ["a", "b", "c"],
                                   np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.0]]))
    write_boards(tmp_path / "b.csv", layout)
    again = read_boards(tmp_path / "b.csv")
    assert again.ids == layout.ids and np.array_equal(again.xyz_m, layout.xyz_m)


@pytest.mark.parametrize("text, message", [
    ("board,id,x,y\nA,1,0,0\nA,2,1,0\nA,3,0,1\nB,3,0,0\nB,4,1,0\nB,5,0,1\n",
     r"boards.csv:5: id '3' is in boards 'A' and 'B'"),
    ("board,id,x,y\nA,1,0,0\nA,1,1,0\nA,3,0,1\n", r"boards.csv:3: id '1' is twice in board 'A'"),
    ("board,id,x,y\nA,1,0,0\nA,2,1,0\n", r"board 'A' has 2 id\(s\); a board needs at least 3"),
    ("board,id,x,y\nA,1,0,0\nA,2,1,0\nA,3,2,0\n", r"the ids of board 'A' lie on one line"),
    ("board,id,x,y\nA,1,0,0\nA,2,one,0\nA,3,0,1\n", r"boards.csv:3: column x is not a number"),
    ("board,id,x,y,z\nA,1,0,0,0\nA,2,1,0,inf\nA,3,0,1,0\n",
     r"boards.csv:3: column z is not finite"),
    ("board,id,x\nA,1,0\n", r"missing column\(s\) y"),
    ("board,id,x,y\n", r"no board targets"),
    ("board,id,x,y\nA,,0,0\nA,2,1,0\nA,3,0,1\n", r"boards.csv:2: empty board or id"),
])
def test_bad_boards_are_input_errors_naming_the_line(tmp_path, text, message):
    with pytest.raises(InputError, match=message):
        read_boards(_write(tmp_path, text))
