"""Board sheets at random poses on the walls and the floor of the rendered room (survey.sheets).

Each sheet is a page of `fisheye targets --board` (pipeline/boards/sheet.py, the same ids and
layout), lying flat on a wall or the floor with a random position and a random rotation in
that plane, wholly on its face and clear of the other sheets. The targets' local frames are
the sheet's, so markers read rotated like those of a sheet taped up at an angle.
"""

import numpy as np

from pipeline.boards.sheet import layout_of, sheet_d_mm, sheets
from pipeline.errors import ConfigError
from pipeline.use.targets import page_size_mm

FACES_USED = ("wall_x_min", "wall_x_max", "wall_y_min", "wall_y_max", "floor")
CLEARANCE_M = 0.05  # between sheets, and from a face's edges
TRIES = 2000


def sheet_d_m(survey, d_m):
    """The targets' d on the sheets of this survey config (A4 at 20 mm: 8 mm)."""
    return sheet_d_mm(page_size_mm(survey.sheet_page), d_m * 1000.0) / 1000.0


def sheet_pages(survey, d_m, n_markers):
    return sheets(survey.sheets, page_size_mm(survey.sheet_page), d_m * 1000.0, n_markers)


def _face_extent(room, face):
    """(centre (3,), half sizes along the face's u and v) of a face."""
    u, v, _ = room.frame(face)
    axis = {"wall_x_min": 0, "wall_x_max": 0, "wall_y_min": 1, "wall_y_max": 1, "floor": 2}[face]
    centre = (room.lower_m + room.upper_m) / 2
    centre[axis] = room.upper_m[axis] if face.endswith("max") else room.lower_m[axis]
    size = room.upper_m - room.lower_m
    return centre, abs(u @ size) / 2, abs(v @ size) / 2


def place_sheets(room, pages, rng):
    """[(face, centre (3,), x axis (3,), y axis (3,), normal (3,))] of each page."""
    radius = 0.5 * float(np.hypot(*pages[0].page_mm)) / 1000.0
    placed = []
    for k in range(len(pages)):
        for _ in range(TRIES):
            face = FACES_USED[int(rng.integers(len(FACES_USED)))] if k >= len(FACES_USED) \
                else FACES_USED[k]
            middle, half_u, half_v = _face_extent(room, face)
            reach = radius + CLEARANCE_M
            if half_u <= reach or half_v <= reach:
                continue
            u, v, n = room.frame(face)
            a, b = rng.uniform(-half_u + reach, half_u - reach), \
                rng.uniform(-half_v + reach, half_v - reach)
            centre = middle + a * u + b * v
            if any(f == face and np.linalg.norm(c - centre) < 2 * reach for f, c, *_ in placed):
                continue
            t = rng.uniform(-np.pi, np.pi)
            x_axis, y_axis = np.cos(t) * u + np.sin(t) * v, -np.sin(t) * u + np.cos(t) * v
            placed.append((face, centre, x_axis, y_axis, n))
            break
        else:
            raise ConfigError(f"survey.sheets: no room for sheet {k + 1} of {len(pages)} on the "
                              "walls and floor; print fewer or smaller sheets")
    return placed


def sheet_targets(room, pages, rng):
    """Targets-field arrays (ids, centres, u, v, normal, face, marker ids) of the sheets and
    the BoardLayout of what they carry."""
    poses = place_sheets(room, pages, rng)
    ids, centre, u_axis, v_axis, normal, faces, markers = [], [], [], [], [], [], []
    for page, (face, middle, x_axis, y_axis, n) in zip(pages, poses):
        local = page.board_xyz_m()
        centre.append(middle + local[:, :1] * x_axis + local[:, 1:2] * y_axis)
        count = len(page.ids)
        ids += page.ids
        u_axis += [x_axis] * count
        v_axis += [y_axis] * count
        normal += [n] * count
        faces += [face] * count
        markers += [int(i) if c else -1 for i, c in zip(page.ids, page.coded)]
    return (tuple(ids), np.vstack(centre), np.array(u_axis), np.array(v_axis),
            np.array(normal), tuple(faces), np.array(markers, int)), layout_of(pages)
