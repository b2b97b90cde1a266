"""The layout table of rigid boards: boards.csv (`board,id,x,y[,z]`, metres) or any caller's rows.

A BoardLayout is what every board source gives the adjustment: each target id belongs to one
board and has coordinates in that board's own frame (z = 0 for a flat sheet). boards.csv is one
source; a ChArUco board (targets.charuco) is another, built with `BoardLayout.from_rows`.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.csv_table import numbers, read_table, record_lines
from pipeline.errors import InputError

MIN_BOARD_IDS = 3  # a rigid pose needs three non-collinear points


@dataclass(frozen=True)
class BoardLayout:
    """ids (N,) target ids, board (N,) board name of each, xyz_m (N, 3) in the board's frame;
    names: the boards in first-seen order. `source` names where it came from, for messages."""

    ids: tuple
    board: tuple
    xyz_m: np.ndarray
    names: tuple
    source: str = "boards"

    @classmethod
    def from_rows(cls, board, ids, xyz_m, source="boards", lines=None):
        """A checked layout: an id in two boards, a repeated id, a board with fewer than
        MIN_BOARD_IDS ids or with collinear ids are InputErrors naming `source` (and the line
        when `lines` gives each row's)."""
        board, ids = tuple(map(str, board)), tuple(map(str, ids))
        xyz = np.asarray(xyz_m, float).reshape(-1, 3)
        where = (lambda i: f"{source}:{lines[i]}") if lines is not None else (lambda i: source)
        seen = {}
        for i, (b, pid) in enumerate(zip(board, ids)):
            if not b or not pid:
                raise InputError(f"{where(i)}: empty board or id")
            if pid in seen:
                other = board[seen[pid]]
                what = f"in boards {other!r} and {b!r}" if other != b else f"twice in board {b!r}"
                raise InputError(f"{where(i)}: id {pid!r} is {what}; a target belongs to one "
                                 "board, once")
            seen[pid] = i
        names = tuple(dict.fromkeys(board))
        code = np.array([names.index(b) for b in board], int)
        for k, name in enumerate(names):
            pts = xyz[code == k]
            if len(pts) < MIN_BOARD_IDS:
                raise InputError(f"{source}: board {name!r} has {len(pts)} id(s); a board needs "
                                 f"at least {MIN_BOARD_IDS} (not on one line)")
            spread = np.linalg.svd(pts - pts.mean(0), compute_uv=False)
            if spread[1] <= 1e-6 * max(spread[0], 1e-300):
                raise InputError(f"{source}: the ids of board {name!r} lie on one line; a "
                                 "rigid board needs three points not on a line")
        return cls(ids, board, xyz, names, source)

    def __len__(self):
        return len(self.ids)

    def index(self):
        return {pid: i for i, pid in enumerate(self.ids)}

    def board_code(self):
        """(N,) index into names of each id's board."""
        lookup = {n: k for k, n in enumerate(self.names)}
        return np.array([lookup[b] for b in self.board], int)

    def of(self, name):
        """(ids, xyz_m) of one board."""
        pick = [i for i, b in enumerate(self.board) if b == name]
        return tuple(self.ids[i] for i in pick), self.xyz_m[pick]

    def merged(self, other):
        """This layout and another's boards (e.g. boards.csv and a ChArUco board)."""
        return BoardLayout.from_rows(self.board + other.board, self.ids + other.ids,
                                     np.vstack([self.xyz_m, other.xyz_m]),
                                     f"{self.source} + {other.source}")


def read_boards(path):
    """boards.csv as a BoardLayout; bad numbers name the file, line and column."""
    table, n = read_table(path, ("board", "id", "x", "y"), ("x", "y", "z"))
    if not n:
        raise InputError(f"{path}: no board targets")
    lines = record_lines(path)
    x, y = (numbers(path, table, k) for k in ("x", "y"))
    if "z" in table:  # an empty z: on the board's plane
        z = numbers(path, {**table, "z": [t if t.strip() else "0" for t in table["z"]]}, "z")
    else:
        z = np.zeros(n)
    return BoardLayout.from_rows(table["board"], table["id"], np.stack([x, y, z], 1),
                                 str(path), lines)


def write_boards(path, layout):
    """boards.csv of a layout (board, id, x, y, z in metres)."""
    from pipeline.io import write_csv

    write_csv(path, ("board", "id", "x", "y", "z"),
              [(b, i, *map(float, p)) for b, i, p in zip(layout.board, layout.ids,
                                                         layout.xyz_m)])
