"""Text files of docs/conventions.md, Files: reference.csv, observations.csv, distances.csv,
points.csv and JSON, read in bulk (pipeline.csv_table) and written atomically
(pipeline.atomic)."""

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.atomic import atomic_write
from pipeline.csv_table import first_duplicate, numbers, read_table, record_line, record_lines
from pipeline.errors import InputError

ROLES = ("control", "check", "tie")
# Image files by suffix: rasters OpenCV reads, and camera RAW (read through rawpy).
RASTER_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
RAW_SUFFIXES = frozenset({".nef", ".nrw", ".cr2", ".cr3", ".crw", ".arw", ".srf", ".sr2", ".dng",
                          ".orf", ".rw2", ".raf", ".pef", ".srw", ".raw", ".rwl", ".3fr", ".iiq",
                          ".erf", ".kdc", ".dcr", ".mrw", ".x3f"})
IMAGE_SUFFIXES = frozenset(RASTER_SUFFIXES) | RAW_SUFFIXES


@dataclass(frozen=True)
class Reference:
    """Object points: ids (N,), xyz_m (N, 3), sigma_m (N, 3) with NaN where not given, roles."""

    ids: tuple
    xyz_m: np.ndarray
    sigma_m: np.ndarray
    roles: tuple

    def index(self):
        return {pid: i for i, pid in enumerate(self.ids)}

    def subset(self, mask):
        mask = np.asarray(mask, bool)
        pick = np.flatnonzero(mask)
        return Reference(tuple(self.ids[i] for i in pick), self.xyz_m[pick],
                         self.sigma_m[pick], tuple(self.roles[i] for i in pick))


@dataclass(frozen=True)
class Observations:
    """Image measurements: images (N,), ids (N,), uv_px (N, 2), sigma_px (N, 2) NaN if absent.

    `extra` holds any further columns by name, as strings.
    """

    images: tuple
    ids: tuple
    uv_px: np.ndarray
    sigma_px: np.ndarray
    extra: dict

    def __len__(self):
        return len(self.ids)

    def image_names(self):
        """Image names in first-seen order."""
        return tuple(dict.fromkeys(self.images))

    def subset(self, mask):
        pick = np.flatnonzero(np.asarray(mask, bool))
        return Observations(tuple(self.images[i] for i in pick), tuple(self.ids[i] for i in pick),
                            self.uv_px[pick], self.sigma_px[pick],
                            {k: [v[i] for i in pick] for k, v in self.extra.items()})


def read_reference(path):
    table, n = read_table(path, ("id", "X", "Y", "Z"), ("X", "Y", "Z", "sX", "sY", "sZ"))
    ids = table["id"]
    if "" in ids:
        raise InputError(f"{path}:{record_line(path, ids.index(''))}: empty id")
    if len(set(ids)) != n:
        i = first_duplicate(ids)
        raise InputError(f"{path}:{record_line(path, i)}: duplicate id {ids[i]!r}")
    roles = [r or "control" for r in table.get("role", [""] * n)]
    if not set(roles) <= set(ROLES):
        i = next(i for i, r in enumerate(roles) if r not in ROLES)
        raise InputError(f"{path}:{record_line(path, i)}: role {roles[i]!r} is not one of "
                         f"{', '.join(ROLES)}")
    if not n:
        raise InputError(f"{path}: no reference points")
    xyz = np.stack([numbers(path, table, k) for k in ("X", "Y", "Z")], 1)
    sig = np.stack([numbers(path, table, k, optional=True) for k in ("sX", "sY", "sZ")], 1)
    return Reference(tuple(ids), xyz, sig, tuple(roles))


OBSERVATION_COLUMNS = ("image", "id", "u", "v", "su", "sv")


@dataclass(frozen=True)
class Distances:
    """Taped distances or scale bars: id1, id2 (N,), distance_m (N,), sd_m (N,) NaN if absent,
    line (N,) of each in the file (for messages)."""

    path: str
    id1: tuple
    id2: tuple
    distance_m: np.ndarray
    sd_m: np.ndarray
    line: tuple

    def __len__(self):
        return len(self.id1)


def read_distances(path):
    """distances.csv (id1,id2,distance_m[,sd_m]); a non-positive distance or sd, a distance
    from a target to itself and an empty file are InputErrors naming the line."""
    table, n = read_table(path, ("id1", "id2", "distance_m"), ("distance_m", "sd_m"))
    if not n:
        raise InputError(f"{path}: no distances")
    id1, id2 = table["id1"], table["id2"]
    lines = record_lines(path)
    for i, (a, b) in enumerate(zip(id1, id2)):
        if not a or not b:
            raise InputError(f"{path}:{lines[i]}: empty id1 or id2")
        if a == b:
            raise InputError(f"{path}:{lines[i]}: a distance from {a!r} to itself; name two "
                             "targets")
    dist = numbers(path, table, "distance_m")
    if (dist <= 0).any():
        i = int(np.argmax(dist <= 0))
        raise InputError(f"{path}:{lines[i]}: distance_m must be positive "
                         f"({table['distance_m'][i].strip()!r})")
    sd = numbers(path, table, "sd_m", optional=True)
    return Distances(str(path), tuple(id1), tuple(id2), dist, sd, tuple(lines))


def read_observations(path):
    table, n = read_table(path, ("image", "id", "u", "v"), OBSERVATION_COLUMNS[2:])
    images, ids = table["image"], table["id"]
    if "" in images or "" in ids:
        i = min(c.index("") for c in (images, ids) if "" in c)
        raise InputError(f"{path}:{record_line(path, i)}: empty image or id")
    # Joined keys hash 2 x faster than tuples; a join that merges two keys (a field with
    # a comma) is confirmed on the tuples.
    if len(set(map(",".join, zip(images, ids)))) != n and len(set(zip(images, ids))) != n:
        i = first_duplicate(list(zip(images, ids)))
        raise InputError(f"{path}:{record_line(path, i)}: duplicate observation of {ids[i]!r} in "
                         f"{images[i]!r}")
    uv = np.stack([numbers(path, table, k) for k in ("u", "v")], 1).reshape(-1, 2)
    sig = np.stack([numbers(path, table, k, optional=True) for k in ("su", "sv")],
                   1).reshape(-1, 2)
    extra = {k: v for k, v in table.items() if k not in OBSERVATION_COLUMNS}
    return Observations(tuple(images), tuple(ids), uv, sig, extra)


def format_value(value):
    """A csv cell: floats as repr (they read back exactly), NaN empty."""
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else repr(float(value))
    return str(value)


def write_csv(path, header, rows):
    """Write rows (sequences) under a header, atomically."""
    def body(handle):
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for row in rows:
            writer.writerow([format_value(v) for v in row])
    atomic_write(path, body, newline="")


def write_observations(path, obs, extra_columns=()):
    header = ["image", "id", "u", "v", "su", "sv", *extra_columns]
    rows = (
        [obs.images[i], obs.ids[i], *obs.uv_px[i], *obs.sigma_px[i],
         *[obs.extra[c][i] for c in extra_columns]]
        for i in range(len(obs))
    )
    write_csv(path, header, rows)


def write_reference(path, ref):
    rows = ([ref.ids[i], *ref.xyz_m[i], *ref.sigma_m[i], ref.roles[i]] for i in range(len(ref.ids)))
    write_csv(path, ["id", "X", "Y", "Z", "sX", "sY", "sZ", "role"], rows)


def json_text(data, default=None):
    """Compact JSON (the C encoder), no NaN; `default` as json.dumps's."""
    return json.dumps(data, allow_nan=False, separators=(",", ":"), default=default)


def write_json(path, data, compact=False):
    """Write `data` as JSON, atomically; `compact` (no indentation) takes the C encoder, about
    20 x faster for a results.json of 25,000 points (json.dump with indent is pure Python)."""
    text = json_text(data) if compact else json.dumps(data, indent=2, allow_nan=False)
    atomic_write(path, lambda h: h.write(text))


POINT_COLUMNS = ("id", "X", "Y", "Z", "sX", "sY", "sZ", "role")


def float_columns(values):
    """The columns of a (N, k) array as lists of each float's repr, the text that both the
    csv module and the JSON encoder write for it: formatting is most of the cost of writing
    25,000 points, so a caller that writes them twice makes this once."""
    values = np.asarray(values, float)
    flat = list(map(repr, values.ravel().tolist()))
    k = values.shape[1]
    return [flat[j::k] for j in range(k)]


def write_points(path, ids, xyz_m, std_m, roles, columns=None):
    """points.csv in the reference.csv form: coordinates and standard deviations in m, a std
    of 0 (a fixed point) left empty, so that the file reads back as a reference.csv.
    `columns`: float_columns of hstack(xyz_m, std_m) where the caller has them already."""
    std = np.asarray(std_m, float).reshape(-1, 3)
    if columns is None:
        columns = float_columns(np.hstack([np.asarray(xyz_m, float).reshape(-1, 3), std]))
    columns = list(columns)
    for k in range(3):
        fixed = np.flatnonzero(~(std[:, k] > 0)).tolist()
        if fixed:
            columns[3 + k] = column = list(columns[3 + k])  # the caller's lists stay as given
            for i in fixed:
                column[i] = ""

    rows = zip(ids, *columns, roles)

    def body(handle):
        handle.write(",".join(POINT_COLUMNS) + "\n")
        if _plain_fields(ids) and _plain_fields(roles):  # 10 x faster than the csv module
            handle.write("".join(map("%s,%s,%s,%s,%s,%s,%s,%s\n".__mod__, rows)))
        else:  # an id that needs quotes
            csv.writer(handle, lineterminator="\n").writerows(rows)
    atomic_write(path, body, newline="")


def _plain_fields(texts):
    """True if no text needs quotes in a csv file (csv.QUOTE_MINIMAL)."""
    joined = "".join(map(str, texts))
    return not any(c in joined for c in ',"\r\n')


def read_json(path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
