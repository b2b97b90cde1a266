"""Text files of docs/conventions.md, Files: reference.csv, observations.csv, and atomic writes.

Readers take the whole file at once: a plain one (no quotes, rows as long as the header) by one
split of its text, any other through the csv module; each numeric column is converted with one
numpy call, and a bad value is an InputError naming the file, line and column.
"""

import csv
import json
import math
import os
import tempfile
from dataclasses import dataclass
from io import StringIO
from itertools import repeat
from pathlib import Path

import numpy as np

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


def _text(path):
    """The whole file as text; utf-8-sig: spreadsheet programs write a byte order mark."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot open ({exc.strerror})") from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8 "
                         "CSV") from exc


def _split_plain(text):
    """(header, columns as lists) of CSV text that needs no csv module: no quotes, no NUL,
    no old Mac line ends, every row as long as the header. None otherwise. One split of the
    whole body instead of a list per row: 3 x faster for 90,000 rows."""
    text = text.replace("\r\n", "\n")
    if '"' in text or "\r" in text or "\0" in text:
        return None
    lines = list(filter(None, text.split("\n")))  # blank lines skipped, as csv.reader does
    if not lines:
        return [], []
    commas = lines[0].count(",")
    if set(map(str.count, lines, repeat(","))) != {commas}:
        return None
    fields = ",".join(lines[1:]).split(",") if len(lines) > 1 else []
    width = commas + 1
    return lines[0].split(","), [fields[k::width] for k in range(width)]


def _split_csv(path, text):
    """(header, columns as lists) through the csv module: short rows padded with empty
    values (like DictReader), long ones cut to the header."""
    try:
        records = list(filter(None, csv.reader(StringIO(text, newline=""))))
    except csv.Error as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from exc
    if not records:
        return [], []
    width = len(records[0])
    rows = records[1:]
    if set(map(len, rows)) - {width}:
        rows = [(r + [""] * (width - len(r)))[:width] for r in rows]
    return records[0], [list(col) for col in zip(*rows)] if rows else [[]] * width


def _table(path, required, numeric=()):
    """({column: list of str}, number of rows) of a CSV file read in bulk: blank lines
    skipped, names stripped; numbers keep their spaces (float() ignores them)."""
    path = Path(path)
    text = _text(path)
    header, columns = _split_plain(text) or _split_csv(path, text)
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; "
                         f"the header must start with {','.join(required)}")
    n = len(columns[0]) if columns else 0
    return {name: col if name in numeric else list(map(str.strip, col))
            for name, col in zip(header, columns)}, n


def _line(path, record):
    """The physical line of data record `record` (0-based), for messages."""
    with open(path, newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle)
        count = -1  # the header
        for row in reader:
            if row:
                if count == record:
                    return reader.line_num
                count += 1
    return record + 2


def _numbers(path, table, key, optional=False):
    """Column `key` as floats (NaN where empty and optional); InputError naming the line of
    the first bad value."""
    text = table.get(key)
    n = len(next(iter(table.values())))
    if text is None or text.count("") == n:
        if optional:
            return np.full(n, math.nan)
        if text is None:
            raise InputError(f"{path}: missing column {key}")
    try:  # the common case in one call: every value a number, or none given
        values = np.array(text, dtype=float)
        empty = np.zeros(n, bool)
    except ValueError:
        empty = np.array([not t.strip() for t in text], bool)
        values = np.array([_float(path, i, key, t) for i, t in enumerate(text)])
    if empty.any() and not optional:
        raise InputError(f"{path}:{_line(path, int(np.argmax(empty)))}: column {key} is empty")
    bad = ~np.isfinite(values) & ~empty
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}:{_line(path, i)}: column {key} is not finite "
                         f"({text[i].strip()!r})")
    if optional and (values <= 0).any():
        i = int(np.argmax(values <= 0))
        raise InputError(f"{path}:{_line(path, i)}: standard deviation {key} must be positive "
                         f"({text[i].strip()!r})")
    return values


def _float(path, record, key, text):
    if not text.strip():
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{path}:{_line(path, record)}: column {key} is not a number "
                         f"({text.strip()!r})") from None


def _first_duplicate(keys):
    seen = set()
    for i, key in enumerate(keys):
        if key in seen:
            return i
        seen.add(key)
    return None


def read_reference(path):
    table, n = _table(path, ("id", "X", "Y", "Z"), ("X", "Y", "Z", "sX", "sY", "sZ"))
    ids = table["id"]
    if "" in ids:
        raise InputError(f"{path}:{_line(path, ids.index(''))}: empty id")
    if len(set(ids)) != n:
        i = _first_duplicate(ids)
        raise InputError(f"{path}:{_line(path, i)}: duplicate id {ids[i]!r}")
    roles = [r or "control" for r in table.get("role", [""] * n)]
    if not set(roles) <= set(ROLES):
        i = next(i for i, r in enumerate(roles) if r not in ROLES)
        raise InputError(f"{path}:{_line(path, i)}: role {roles[i]!r} is not one of "
                         f"{', '.join(ROLES)}")
    if not n:
        raise InputError(f"{path}: no reference points")
    xyz = np.stack([_numbers(path, table, k) for k in ("X", "Y", "Z")], 1)
    sig = np.stack([_numbers(path, table, k, optional=True) for k in ("sX", "sY", "sZ")], 1)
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


def _record_lines(path):
    """The physical line of every data record (blank lines skipped), for messages."""
    with open(path, newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle)
        return [reader.line_num for row in reader if row][1:]


def read_distances(path):
    """distances.csv (id1,id2,distance_m[,sd_m]); a non-positive distance or sd, a distance
    from a target to itself and an empty file are InputErrors naming the line."""
    table, n = _table(path, ("id1", "id2", "distance_m"), ("distance_m", "sd_m"))
    if not n:
        raise InputError(f"{path}: no distances")
    id1, id2 = table["id1"], table["id2"]
    lines = _record_lines(path)
    for i, (a, b) in enumerate(zip(id1, id2)):
        if not a or not b:
            raise InputError(f"{path}:{lines[i]}: empty id1 or id2")
        if a == b:
            raise InputError(f"{path}:{lines[i]}: a distance from {a!r} to itself; name two "
                             "targets")
    dist = _numbers(path, table, "distance_m")
    if (dist <= 0).any():
        i = int(np.argmax(dist <= 0))
        raise InputError(f"{path}:{lines[i]}: distance_m must be positive "
                         f"({table['distance_m'][i].strip()!r})")
    sd = _numbers(path, table, "sd_m", optional=True)
    return Distances(str(path), tuple(id1), tuple(id2), dist, sd, tuple(lines))


def read_observations(path):
    table, n = _table(path, ("image", "id", "u", "v"), OBSERVATION_COLUMNS[2:])
    images, ids = table["image"], table["id"]
    if "" in images or "" in ids:
        i = min(c.index("") for c in (images, ids) if "" in c)
        raise InputError(f"{path}:{_line(path, i)}: empty image or id")
    # Joined keys hash 2 x faster than tuples; a join that merges two keys (a field with
    # a comma) is confirmed on the tuples.
    if len(set(map(",".join, zip(images, ids)))) != n and len(set(zip(images, ids))) != n:
        i = _first_duplicate(list(zip(images, ids)))
        raise InputError(f"{path}:{_line(path, i)}: duplicate observation of {ids[i]!r} in "
                         f"{images[i]!r}")
    uv = np.stack([_numbers(path, table, k) for k in ("u", "v")], 1).reshape(-1, 2)
    sig = np.stack([_numbers(path, table, k, optional=True) for k in ("su", "sv")],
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


def _hostname():
    """socket.gethostname(), from os.uname where there is one (importing socket costs 3 ms
    of every command)."""
    if hasattr(os, "uname"):
        return os.uname().nodename
    import socket  # Windows

    return socket.gethostname()


_HOST = _hostname().replace("-", "_")[:40] or "host"


def temp_prefix(path, pid=None):
    """Temporary files of `path` are .<name>.tmp-<host>-<pid>-<random>: a later writer of the
    same file removes those of dead processes on this host (a run killed with -9, or a lost
    disk, never gets to clean up; a live writer's, or another host's, are left alone)."""
    path = Path(path)
    return f".{path.name}.tmp-{_HOST}-{os.getpid() if pid is None else pid}-"


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temps(path):
    """Remove the leftover temporary files whose writing process has died: those of file
    `path`, or of every file in `path` when it is a folder."""
    path = Path(path)
    folder, name = (path, None) if path.is_dir() else (path.parent, path.name)
    marker = f".tmp-{_HOST}-"
    try:
        candidates = [p for p in folder.iterdir() if p.name.startswith(".")
                      and marker in p.name and (name is None or p.name.startswith(f".{name}."))]
    except OSError:
        return
    for leftover in candidates:
        pid = leftover.name.rsplit(marker, 1)[1].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            leftover.unlink(missing_ok=True)


def check_output_file(path, inputs=(), option="--out"):
    """Refuse, before any work, an output path that is a folder, one of the inputs, or in a
    folder that cannot be written, with what to give instead."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path} is a folder; give a file path, e.g. "
                         f"{path / 'camera.yaml'}")
    for given in inputs:
        if path.exists() and Path(given).exists() and path.resolve() == Path(given).resolve():
            raise InputError(f"{option} {path} is the input {given}; give another file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder {parent} is not writable; choose "
                         "another place")


def atomic_write(path, write_body, newline=None, clean=True):
    """Write through a temporary file in the same folder and rename, so no half file remains.
    clean: first remove the leftovers of dead writers of this file (a writer of many files in
    one folder sweeps the folder once instead)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if clean:
        remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are for sharing
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as handle:
            write_body(handle)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
