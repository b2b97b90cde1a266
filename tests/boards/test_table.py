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


def test_sheet_design_holds_40_targets_from_a4_to_a0():
    from pipeline.boards.sheet import sheet, sheet_d_mm

    for page in [(210, 297), (297, 420), (420, 594), (594, 841), (841, 1189)]:
        d = sheet_d_mm(page, 20.0)
        s = sheet("B1", page, d, 0)
        assert len(s.ids) >= 40 and s.coded.sum() >= 6
        # Every target square (2 d) and marker (5 d) on the paper, none overlapping another.
        xy = np.c_[s.x_mm, s.y_mm]
        gap = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 1e9
        assert gap.min() >= 3 * d - 1e-9
        reach = np.where(s.coded, 2.5 * d, d)  # half the marker's width, or of the square
        assert (s.x_mm - reach >= 8.0).all() and (s.x_mm + reach <= page[0] - 8.0).all()
        assert (s.y_mm - d >= 16.0).all() and (s.y_mm[s.coded] + 7 * d <= page[1] - 22.0).all()
    assert sheet_d_mm((210, 297), 20.0) == 8.0 and sheet_d_mm((594, 841), 20.0) == 20.0


def test_a_page_too_small_for_40_targets_is_refused():
    from pipeline.boards.sheet import sheet_d_mm

    with pytest.raises(InputError, match="cannot hold 40 targets"):
        sheet_d_mm((40, 60), 20.0)
