"""Text files of docs/conventions.md, Files: reference.csv, observations.csv, and atomic writes.

Readers validate as they go and raise InputError naming the file, line and column.
"""

import csv
import json
import math
import os
import socket
import tempfile
from dataclasses import dataclass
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


def _rows(path, required):
    path = Path(path)
    try:
        # utf-8-sig: spreadsheet programs write a byte order mark before the header.
        handle = open(path, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{path}: cannot open ({exc.strerror})") from exc
    with handle:
        try:
            yield from _parse(path, handle, required)
        except UnicodeDecodeError as exc:
            raise InputError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8 "
                             "CSV") from exc
        except csv.Error as exc:
            raise InputError(f"{path}: not a readable CSV ({exc})") from exc


def _parse(path, handle, required):
    reader = csv.DictReader(handle)
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; "
                         f"the header must start with {','.join(required)}")
    reader.fieldnames = header
    for line, row in enumerate(reader, start=2):
        yield line, {k: (v.strip() if isinstance(v, str) else v) for k, v in row.items()}


def _number(path, line, row, key, optional=False):
    text = row.get(key)
    if text in (None, ""):
        if optional:
            return math.nan
        raise InputError(f"{path}:{line}: column {key} is empty")
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{path}:{line}: column {key} is not a number ({text!r})") from None
    if not math.isfinite(value):
        raise InputError(f"{path}:{line}: column {key} is not finite ({text!r})")
    if optional and value <= 0:
        raise InputError(f"{path}:{line}: standard deviation {key} must be positive ({text!r})")
    return value


def read_reference(path):
    ids, xyz, sig, roles, seen = [], [], [], [], set()
    for line, row in _rows(path, ("id", "X", "Y", "Z")):
        pid = row["id"]
        if not pid:
            raise InputError(f"{path}:{line}: empty id")
        if pid in seen:
            raise InputError(f"{path}:{line}: duplicate id {pid!r}")
        seen.add(pid)
        role = row.get("role") or "control"
        if role not in ROLES:
            raise InputError(f"{path}:{line}: role {role!r} is not one of {', '.join(ROLES)}")
        ids.append(pid)
        xyz.append([_number(path, line, row, k) for k in ("X", "Y", "Z")])
        sig.append([_number(path, line, row, k, optional=True) for k in ("sX", "sY", "sZ")])
        roles.append(role)
    if not ids:
        raise InputError(f"{path}: no reference points")
    return Reference(tuple(ids), np.array(xyz, float).reshape(-1, 3),
                     np.array(sig, float).reshape(-1, 3), tuple(roles))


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
    id1, id2, dist, sd, lines = [], [], [], [], []
    for line, row in _rows(path, ("id1", "id2", "distance_m")):
        a, b = row["id1"], row["id2"]
        if not a or not b:
            raise InputError(f"{path}:{line}: empty id1 or id2")
        if a == b:
            raise InputError(f"{path}:{line}: a distance from {a!r} to itself; name two targets")
        value = _number(path, line, row, "distance_m")
        if value <= 0:
            raise InputError(f"{path}:{line}: distance_m must be positive ({row['distance_m']!r})")
        id1.append(a)
        id2.append(b)
        dist.append(value)
        sd.append(_number(path, line, row, "sd_m", optional=True))
        lines.append(line)
    if not id1:
        raise InputError(f"{path}: no distances")
    return Distances(str(path), tuple(id1), tuple(id2), np.array(dist), np.array(sd),
                     tuple(lines))


def read_observations(path):
    images, ids, uv, sig, extra, seen = [], [], [], [], {}, set()
    for line, row in _rows(path, ("image", "id", "u", "v")):
        key = (row["image"], row["id"])
        if not key[0] or not key[1]:
            raise InputError(f"{path}:{line}: empty image or id")
        if key in seen:
            raise InputError(f"{path}:{line}: duplicate observation of {key[1]!r} in {key[0]!r}")
        seen.add(key)
        images.append(key[0])
        ids.append(key[1])
        uv.append([_number(path, line, row, "u"), _number(path, line, row, "v")])
        sig.append([_number(path, line, row, k, optional=True) for k in ("su", "sv")])
        for name, value in row.items():
            if name not in ("image", "id", "u", "v", "su", "sv") and name is not None:
                extra.setdefault(name, []).append(value)
    return Observations(tuple(images), tuple(ids), np.array(uv, float).reshape(-1, 2),
                        np.array(sig, float).reshape(-1, 2), extra)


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


_HOST = socket.gethostname().replace("-", "_")[:40] or "host"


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


def write_json(path, data):
    atomic_write(path, lambda h: json.dump(data, h, indent=2, allow_nan=False))


def read_json(path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
