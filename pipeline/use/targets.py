"""Printable sheets of the configured target design (docs/conventions.md), physically to scale.

A target is drawn in its local frame (origin at the disc centre, v up, lengths in units of
d): a white disc of diameter d on a black square of side 2 d (polarity bright) or a black disc
on the white paper (dark), and for a coded id an ArUco marker of side marker_side * d centred
marker_offset * d below the disc. Each target sits in a cell with d/2 of paper around it and
its id below; cells fill pages in rows. Page coordinates are mm from the top-left corner of the
page, x right, y down; PNG pixel (u, v) = (x, y) * dpi / 25.4 - 0.5 (our pixel origin).
"""

import re
from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.errors import ConfigError, InputError

PAGES_MM = {"A4": (210.0, 297.0), "A3": (297.0, 420.0), "A2": (420.0, 594.0),
            "A1": (594.0, 841.0), "A0": (841.0, 1189.0), "letter": (215.9, 279.4)}
MARGIN_MM = 8.0
HEADER_MM = 8.0
FOOTER_MM = 14.0


def aruco_dictionary(name):
    """cv2.aruco predefined dictionary by config name (e.g. DICT_4X4_250)."""
    if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        valid = ", ".join(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
        raise ConfigError(f"targets.dictionary: {name!r} is not a cv2.aruco dictionary; "
                          f"valid: {valid}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


@dataclass(frozen=True)
class TargetDesign:
    """The `targets:` config in mm: disc diameter, marker side and offset, polarity."""

    d_mm: float
    marker_side: float
    marker_offset: float
    polarity: str
    dictionary: str

    @classmethod
    def from_config(cls, targets):
        aruco_dictionary(targets.dictionary)  # fail early on a bad name
        return cls(targets.dot_diameter_m * 1000.0, targets.marker_side, targets.marker_offset,
                   targets.polarity, targets.dictionary)

    def n_codes(self):
        return aruco_dictionary(self.dictionary).bytesList.shape[0]

    def is_coded(self, target_id):
        """Coded when the id is a marker id of the dictionary (a decimal integer below its size)."""
        return target_id.isdigit() and int(target_id) < self.n_codes()

    def extent_mm(self, coded):
        """(half width, above, below) of a target around its disc centre, in mm."""
        d = self.d_mm
        half = 1.0 if self.polarity == "bright" else 0.5
        below = half
        if coded:
            below = max(below, self.marker_offset + self.marker_side / 2.0)
            return max(half, self.marker_side / 2.0) * d, half * d, below * d
        return half * d, half * d, below * d

    def marker_modules(self, target_id):
        """(n, n) bool array, True for white modules, border included."""
        dictionary = aruco_dictionary(self.dictionary)
        n = dictionary.markerSize + 2
        return cv2.aruco.generateImageMarker(dictionary, int(target_id), n, borderBits=1) > 127


@dataclass(frozen=True)
class Placement:
    """Where a target's disc centre lies on which page (0-based), in page mm (y down)."""

    target_id: str
    page: int
    x_mm: float
    y_mm: float
    coded: bool


def page_size_mm(spec):
    """Portrait (width, height) in mm from A4, A3, A2, letter or 'WxH' in mm."""
    if spec in PAGES_MM:
        return PAGES_MM[spec]
    match = re.fullmatch(r"\s*([0-9.]+)\s*[xX]\s*([0-9.]+)\s*", spec)
    if not match:
        raise InputError(f"--page {spec!r}: give {', '.join(PAGES_MM)} or WxH in mm, e.g. 500x700")
    width, height = float(match[1]), float(match[2])
    if width <= 2 * MARGIN_MM or height <= 2 * MARGIN_MM + HEADER_MM + FOOTER_MM:
        raise InputError(f"--page {spec!r}: too small for margins, header and scale bar")
    return width, height


def parse_ids(text):
    """'0-9,15,P1' -> ('0', ..., '9', '15', 'P1'): integer ranges and single ids."""
    ids = []
    for token in (t.strip() for t in text.split(",")):
        if not token:
            continue
        span = re.fullmatch(r"(\d+)-(\d+)", token)
        if span:
            lo, hi = int(span[1]), int(span[2])
            if hi < lo:
                raise InputError(f"--ids: range {token!r} runs backwards")
            ids += [str(i) for i in range(lo, hi + 1)]
        else:
            ids.append(token)
    if not ids:
        raise InputError(f"--ids {text!r}: no ids")
    if len(set(ids)) != len(ids):
        raise InputError(f"--ids {text!r}: an id appears twice")
    return tuple(ids)


def cell_size_mm(design, coded):
    half, above, below = design.extent_mm(coded)
    pad = design.d_mm / 2.0
    return 2 * half + 2 * pad, above + below + 2 * pad


def _grid(page_mm, cell_mm):
    usable_w = page_mm[0] - 2 * MARGIN_MM
    usable_h = page_mm[1] - 2 * MARGIN_MM - HEADER_MM - FOOTER_MM
    return int(usable_w // cell_mm[0]), int(usable_h // cell_mm[1])


def layout(ids, design, page_spec):
    """Page size (w, h) mm in the better orientation and a Placement per id."""
    portrait = page_size_mm(page_spec)
    coded = [design.is_coded(i) for i in ids]
    cell = cell_size_mm(design, any(coded))
    options = [portrait, portrait[::-1]]
    counts = [np.prod(_grid(p, cell)) for p in options]
    page = options[int(np.argmax(counts))]
    cols, rows = _grid(page, cell)
    if cols * rows == 0:
        raise InputError(f"a target of d = {design.d_mm:g} mm needs a cell of {cell[0]:.0f} x "
                         f"{cell[1]:.0f} mm, more than a {page_spec} page holds; choose a "
                         "larger --page or a smaller targets.dot_diameter_m")
    # Centre the grid on the page so that cut margins are even.
    left = (page[0] - cols * cell[0]) / 2.0
    top = MARGIN_MM + HEADER_MM + (page[1] - 2 * MARGIN_MM - HEADER_MM - FOOTER_MM
                                   - rows * cell[1]) / 2.0
    _, above, _ = design.extent_mm(any(coded))
    placements = []
    for k, (target_id, is_coded) in enumerate(zip(ids, coded)):
        page_index, slot = divmod(k, cols * rows)
        row, col = divmod(slot, cols)
        x = left + (col + 0.5) * cell[0]
        y = top + row * cell[1] + design.d_mm / 2.0 + above
        placements.append(Placement(target_id, page_index, x, y, is_coded))
    return page, cell, placements
