"""A ChArUco board's layout (targets.charuco, docs/charuco.md): cv2.aruco's board, its inner
corners as targets c<N> and its printed reflectance.

The board frame is OpenCV's: origin at the outer corner of the first square, x along the
squares_x side, y along the squares_y side (down the board as printed), z = x cross y into the
board, so a camera sees the printed face from z < 0. Square (i, j) is black where i and j have
the same parity (with legacy_pattern and an even squares_y, the opposite); markers sit centred
in the white squares, ids 0, 1, ... row by row. Inner corner N = j (squares_x - 1) + i lies at
((i + 1) square, (j + 1) square, 0), OpenCV's numbering.
"""

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from pipeline.errors import ConfigError
from pipeline.io import Reference

WHITE = 0.9
BLACK = 0.05


def dictionary(name, key="targets.charuco.dictionary"):
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise ConfigError(f"{key}: {name!r} is not a cv2.aruco predefined dictionary "
                          "(e.g. DICT_4X4_250)")
    return cv2.aruco.getPredefinedDictionary(code)


def corner_id(n):
    return f"c{int(n)}"


@dataclass(frozen=True)
class Board:
    """The layout of targets.charuco (a CharucoConfig)."""

    cfg: object

    @cached_property
    def cv_board(self):
        c = self.cfg
        board = cv2.aruco.CharucoBoard((c.squares_x, c.squares_y), c.square_m, c.marker_m,
                                       dictionary(c.dictionary))
        board.setLegacyPattern(bool(c.legacy_pattern))
        return board

    @property
    def n_corners(self):
        return (self.cfg.squares_x - 1) * (self.cfg.squares_y - 1)

    @cached_property
    def corners_m(self):
        """(N, 3) board-frame coordinates of the inner corners, in OpenCV's order."""
        return np.asarray(self.cv_board.getChessboardCorners(), float).reshape(-1, 3)

    @property
    def ids(self):
        return tuple(corner_id(n) for n in range(self.n_corners))

    @property
    def grid(self):
        """(N, 2) integer (i, j) of each inner corner (its square indices, from 0)."""
        n = np.arange(self.n_corners)
        return np.stack([n % (self.cfg.squares_x - 1), n // (self.cfg.squares_x - 1)], -1)

    def reference(self):
        """The layout as reference.csv data: every corner a fixed control point (board frame)."""
        n = self.n_corners
        return Reference(self.ids, self.corners_m.copy(), np.full((n, 3), np.nan),
                         ("control",) * n)

    def black(self, i, j):
        """True where square (i, j) is black."""
        flip = self.cfg.legacy_pattern and self.cfg.squares_y % 2 == 0
        return ((i % 2) == (j % 2)) != flip

    @cached_property
    def _marker_bits(self):
        """(n_markers, n, n) bool, True where white; row 0 at the smallest y."""
        d = self.cv_board.getDictionary()
        n = d.markerSize + 2
        ids = np.asarray(self.cv_board.getIds()).ravel()
        return np.stack([cv2.aruco.generateImageMarker(d, int(k), n, 1) > 127 for k in ids])

    @cached_property
    def _marker_index(self):
        """(squares_y, squares_x) index of the marker in each square, -1 in black ones."""
        c = self.cfg
        j, i = np.mgrid[:c.squares_y, :c.squares_x]
        white = ~self.black(i, j)
        index = np.full(white.shape, -1)
        index[white] = np.arange(white.sum())
        return index

    def reflectance(self, xy, margin_m=None, background=0.3):
        """Linear reflectance at board-frame points (..., 2) (x, y in metres): the printed
        board with a white margin of one square (margin_m), `background` beyond."""
        c = self.cfg
        s = c.square_m
        margin = s if margin_m is None else margin_m
        x, y = xy[..., 0], xy[..., 1]
        width, height = c.squares_x * s, c.squares_y * s
        value = np.full(x.shape, background, float)
        paper = (x >= -margin) & (x <= width + margin) & (y >= -margin) & (y <= height + margin)
        value[paper] = WHITE
        inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        i = np.floor(x[inside] / s).astype(int)
        j = np.floor(y[inside] / s).astype(int)
        v = np.where(self.black(i, j), BLACK, WHITE)
        k = self._marker_index[j, i]
        bits = self._marker_bits
        n = bits.shape[1]
        module = c.marker_m / n
        offset = (s - c.marker_m) / 2
        col = np.floor((x[inside] - i * s - offset) / module).astype(int)
        row = np.floor((y[inside] - j * s - offset) / module).astype(int)
        in_marker = (k >= 0) & (col >= 0) & (col < n) & (row >= 0) & (row < n)
        v[in_marker] = np.where(bits[k[in_marker], row[in_marker], col[in_marker]], WHITE, BLACK)
        value[inside] = v
        return value
