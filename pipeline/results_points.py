"""The object points of results.json as arrays: PointTable, a read-only {id: ObjectPoint}.

25,000 points are 75,000 Estimates as Python objects: building them, and nesting them into
dicts for the JSON, took longer than the adjustment's iterations. A PointTable keeps the ids,
coordinates, standard deviations and roles as arrays, gives an ObjectPoint only when one is
looked up, and writes and reads the results.json "points" object in one pass over lists.
PointOffsets does the same for the check points' offsets (check_points.points).
Estimate and ObjectPoint (and the strict-reading helpers) live here so that results.py and
this module share them without an import cycle.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from json.encoder import encode_basestring_ascii

import numpy as np

from pipeline.errors import InputError
from pipeline.io import float_columns

XYZ = ("X", "Y", "Z")


def need(mapping, key, where):
    if not isinstance(mapping, dict):
        raise InputError(f"{where}: expected a JSON object")
    if key not in mapping:
        raise InputError(f"{where}: missing key {key!r}; expected a results.json "
                         "(docs/conventions.md) written by `fisheye adjust` or `fisheye run`")
    return mapping[key]


def number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class Estimate:
    """An adjusted value and its a posteriori standard deviation (0 for a fixed one)."""

    value: float
    std: float

    def to_json(self):
        return {"value": self.value, "std": self.std}

    @classmethod
    def from_json(cls, data, where):
        return cls(number(need(data, "value", where), f"{where}.value"),
                   number(need(data, "std", where), f"{where}.std"))


@dataclass(frozen=True)
class ObjectPoint:
    xyz: tuple            # three Estimates X, Y, Z [m]
    role: str             # control | check | tie

    def to_json(self):
        return {**{ax: e.to_json() for ax, e in zip(XYZ, self.xyz)}, "role": self.role}

    @classmethod
    def from_json(cls, data, where):
        return cls(tuple(Estimate.from_json(need(data, ax, where), f"{where}.{ax}")
                         for ax in XYZ), need(data, "role", where))


class _Table(Mapping):
    """A read-only {point id: entry} over arrays, the entry built when it is looked up."""

    def __init__(self, ids):
        self.ids = tuple(ids)
        self._index = None

    def _row(self, pid):
        if self._index is None:
            self._index = {p: i for i, p in enumerate(self.ids)}
        return self._index[pid]

    def __iter__(self):
        return iter(self.ids)

    def __len__(self):
        return len(self.ids)

    def _json(self, fmt, columns):
        """{"id":fmt % (columns of a row),...}: one format per point, the text json.dumps
        writes for the same dicts (a float's repr is what the encoder writes)."""
        rows = zip(map(encode_basestring_ascii, self.ids), *columns)
        return "{" + ",".join(map(fmt.__mod__, rows)) + "}"


class PointTable(_Table):
    """{point id: ObjectPoint} over arrays: ids (P,), xyz_m (P, 3), std_m (P, 3) (0 for a
    fixed coordinate), roles (P,)."""

    def __init__(self, ids, xyz_m, std_m, roles):
        super().__init__(ids)
        self.xyz_m = np.asarray(xyz_m, float).reshape(-1, 3)
        self.std_m = np.asarray(std_m, float).reshape(-1, 3)
        self.roles = tuple(roles)
        self._columns = None

    @classmethod
    def from_points(cls, points):
        """A PointTable of a {id: ObjectPoint} mapping."""
        if isinstance(points, PointTable):
            return points
        values = list(points.values())
        return cls(points.keys(), [[e.value for e in p.xyz] for p in values],
                   [[e.std for e in p.xyz] for p in values], [p.role for p in values])

    def __getitem__(self, pid):
        i = self._row(pid)
        return ObjectPoint(tuple(Estimate(float(v), float(s))
                                 for v, s in zip(self.xyz_m[i], self.std_m[i])), self.roles[i])

    def __eq__(self, other):
        if isinstance(other, PointTable):
            return (self.ids == other.ids and self.roles == other.roles
                    and np.array_equal(self.xyz_m, other.xyz_m)
                    and np.array_equal(self.std_m, other.std_m))
        return Mapping.__eq__(self, other)

    __hash__ = None

    def __repr__(self):
        return f"PointTable({len(self)} points)"

    def arrays(self):
        """(ids, xyz (P, 3) m, std (P, 3) m, roles)."""
        return self.ids, self.xyz_m, self.std_m, self.roles

    def to_json(self):
        """The results.json "points" object, key for key as ObjectPoint.to_json."""
        rows = np.hstack([self.xyz_m, self.std_m]).tolist()
        return {pid: {"X": {"value": r[0], "std": r[3]}, "Y": {"value": r[1], "std": r[4]},
                      "Z": {"value": r[2], "std": r[5]}, "role": role}
                for pid, r, role in zip(self.ids, rows, self.roles)}

    POINT_JSON = ('%s:{"X":{"value":%s,"std":%s},"Y":{"value":%s,"std":%s},'
                  '"Z":{"value":%s,"std":%s},"role":%s}')

    def float_columns(self):
        """io.float_columns of (X, Y, Z, sX, sY, sZ), made once for results.json and
        points.csv."""
        if self._columns is None:
            self._columns = float_columns(np.hstack([self.xyz_m, self.std_m]))
        return self._columns

    def json_text(self):
        """json.dumps(self.to_json(), separators=(",", ":")), text for text (a float's repr
        is what the encoder writes), by one format per point: 5 x faster than building and
        encoding 25,000 nested dicts. ValueError for a non-finite value, as json.dumps."""
        if not (np.isfinite(self.xyz_m).all() and np.isfinite(self.std_m).all()):
            raise ValueError("Out of range float values are not JSON compliant")
        x, y, z, sx, sy, sz = self.float_columns()
        quoted = {role: encode_basestring_ascii(role) for role in set(self.roles)}
        return self._json(self.POINT_JSON, (x, sx, y, sy, z, sz,
                                            map(quoted.__getitem__, self.roles)))

    @classmethod
    def from_json(cls, data, where):
        """Read a "points" object strictly; the first bad entry is an InputError naming it."""
        try:
            rows = [(p["X"]["value"], p["Y"]["value"], p["Z"]["value"], p["X"]["std"],
                     p["Y"]["std"], p["Z"]["std"], p["role"]) for p in data.values()]
            values = np.array([r[:6] for r in rows], float).reshape(-1, 6)
            exact = all(type(v) in (int, float) for r in rows for v in r[:6])
        except (TypeError, KeyError, ValueError, AttributeError):
            exact = False
        if not exact or not np.isfinite(values).all():
            # the slow path names the first bad entry
            return cls.from_points({pid: ObjectPoint.from_json(p, f"{where}.{pid}")
                                    for pid, p in data.items()})
        return cls(data.keys(), values[:, :3], values[:, 3:], [r[6] for r in rows])


OFFSETS = ("dX", "dY", "dZ")


class PointOffsets(_Table):
    """check_points.points of results.json, {point id: {"dX", "dY", "dZ"}} in mm, over the
    arrays ids (P,) and d_mm (P, 3): like PointTable, no 25,000 dicts to build and encode."""

    JSON = '%s:{"dX":%s,"dY":%s,"dZ":%s}'

    def __init__(self, ids, d_mm):
        super().__init__(ids)
        self.d_mm = np.asarray(d_mm, float).reshape(-1, 3)

    def __getitem__(self, pid):
        return dict(zip(OFFSETS, self.d_mm[self._row(pid)].tolist()))

    def __repr__(self):
        return f"PointOffsets({len(self)} points)"

    def to_json(self):
        return {pid: dict(zip(OFFSETS, d)) for pid, d in zip(self.ids, self.d_mm.tolist())}

    def json_text(self):
        """json.dumps(self.to_json(), separators=(",", ":")), text for text."""
        if not np.isfinite(self.d_mm).all():
            raise ValueError("Out of range float values are not JSON compliant")
        return self._json(self.JSON, float_columns(self.d_mm))
