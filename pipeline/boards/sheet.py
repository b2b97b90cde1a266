"""Board sheets: a dense grid of uncoded dots with coded targets among them, one board a page.

The targets are those of SPEC section 3 (a disc of diameter d on a black square of side 2 d; a
coded one has its ArUco marker of side 5 d centred 4.5 d below the disc), on a square grid of
pitch 3 d (1 d of paper between neighbouring squares). A coded target sits at every grid node
(c, r) with c = 1, 4, 7, ... and r = 0, 3, 6, ... (rows counted from the top) whose marker fits
on the grid; its marker takes the place of the 2 x 3 dots below it. So every 3 x 3 nodes of
the page hold one coded target, and every dot has a coded target within 3 pitches: each part
of the sheet is identified from the coded ones (pipeline.boards.identify).

The page keeps the margins, header and scale-bar footer of `fisheye targets`. d is the
configured targets.dot_diameter_m unless the page would then hold fewer than MIN_TARGETS
targets; it is then the largest d in steps of 0.5 mm that gives MIN_TARGETS (A4: 8 mm, 44
targets, 6 of them coded).

Board frame: origin at the page centre, x right, y up, z out of the printed face (metres), so
a target's local frame (u, v, n) is the board's (x, y, z). Page coordinates are mm from the
top-left corner, y down (pipeline.use.targets).
"""

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError

MIN_TARGETS = 40
PITCH = 3.0  # grid pitch in units of d
MARGIN_MM, HEADER_MM, FOOTER_MM = 8.0, 8.0, 14.0  # as pipeline.use.targets


@dataclass(frozen=True)
class Sheet:
    """One board page: d_mm, page_mm (w, h), and per target its id, page position (mm, y
    down) and whether it is coded (its id is then its marker id)."""

    board: str
    d_mm: float
    page_mm: tuple
    ids: tuple
    x_mm: np.ndarray
    y_mm: np.ndarray
    coded: np.ndarray

    def board_xyz_m(self):
        """(N, 3) target coordinates in the board frame (module docstring)."""
        x = (self.x_mm - self.page_mm[0] / 2) / 1000.0
        y = -(self.y_mm - self.page_mm[1] / 2) / 1000.0
        return np.stack([x, y, np.zeros_like(x)], 1)


def _grid(page_mm, d_mm):
    pitch = PITCH * d_mm
    cols = int((page_mm[0] - 2 * MARGIN_MM) // pitch)
    rows = int((page_mm[1] - 2 * MARGIN_MM - HEADER_MM - FOOTER_MM) // pitch)
    return cols, rows


def _nodes(cols, rows):
    """(col, row, coded) of every target node of a cols x rows grid."""
    sites = [(c, r) for c in range(1, cols - 1, 3) for r in range(0, rows - 2, 3)]
    taken = {(c + dc, r + dr) for c, r in sites for dc in (-1, 0, 1) for dr in (1, 2)}
    coded = set(sites)
    return [(c, r, (c, r) in coded) for r in range(rows) for c in range(cols)
            if (c, r) not in taken]


def count(page_mm, d_mm):
    cols, rows = _grid(page_mm, d_mm)
    return len(_nodes(cols, rows)) if cols >= 3 and rows >= 3 else 0


def sheet_d_mm(page_mm, d_mm):
    """The configured d, or the largest smaller one (0.5 mm steps) giving MIN_TARGETS."""
    if count(page_mm, d_mm) >= MIN_TARGETS:
        return d_mm
    for d in np.arange(np.floor(d_mm * 2) / 2, 0.99, -0.5):
        if count(page_mm, d) >= MIN_TARGETS:
            return float(d)
    raise InputError(f"a {page_mm[0]:g} x {page_mm[1]:g} mm page cannot hold {MIN_TARGETS} "
                     "targets; choose a larger --page")


def sheet(board, page_mm, d_mm, first_marker):
    """The Sheet of one page; coded ids count up from first_marker, dots are '<board>.<k>'."""
    cols, rows = _grid(page_mm, d_mm)
    nodes = _nodes(cols, rows)
    pitch = PITCH * d_mm
    left = (page_mm[0] - (cols - 1) * pitch) / 2
    top = MARGIN_MM + HEADER_MM + (page_mm[1] - 2 * MARGIN_MM - HEADER_MM - FOOTER_MM
                                   - (rows - 1) * pitch) / 2
    ids, marker, dot = [], first_marker, 0
    for _, _, coded in nodes:
        if coded:
            ids.append(str(marker))
            marker += 1
        else:
            ids.append(f"{board}.{dot}")
            dot += 1
    c = np.array([n[0] for n in nodes], float)
    r = np.array([n[1] for n in nodes], float)
    return Sheet(board, float(d_mm), tuple(page_mm), tuple(ids), left + c * pitch,
                 top + r * pitch, np.array([n[2] for n in nodes], bool))


def sheets(n_pages, page_mm, d_mm, n_markers, first_marker=0, prefix="B"):
    """n_pages Sheets (boards B1, B2, ...) with consecutive marker ids; InputError when the
    dictionary has too few markers."""
    d = sheet_d_mm(page_mm, d_mm)
    out, marker = [], first_marker
    for k in range(n_pages):
        page = sheet(f"{prefix}{k + 1}", page_mm, d, marker)
        marker += int(page.coded.sum())
        out.append(page)
    if marker > n_markers:
        raise InputError(f"{n_pages} board sheets need markers {first_marker}..{marker - 1}, "
                         f"the dictionary has {n_markers}; print fewer pages or use a larger "
                         "dictionary")
    return out


def layout_of(pages):
    """The BoardLayout (pipeline.boards.table) of printed sheets: board = page."""
    from pipeline.boards.table import BoardLayout

    return BoardLayout.from_rows([p.board for p in pages for _ in p.ids],
                                 [i for p in pages for i in p.ids],
                                 np.vstack([p.board_xyz_m() for p in pages]), "boards.csv")
