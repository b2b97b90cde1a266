"""The object points of results.json as arrays: PointTable, a read-only {id: ObjectPoint}.

25,000 points are 75,000 Estimates as Python objects: building them, and nesting them into
dicts for the JSON, took longer than the adjustment's iterations. A PointTable keeps the ids,
coordinates, standard deviations and roles as arrays, gives an ObjectPoint only when one is
looked up, and writes and reads the results.json "points" object in one pass over lists.
Estimate and ObjectPoint (and the strict-reading helpers) live here so that results.py and
this module share them without an import cycle.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from json.encoder import encode_basestring_ascii

import numpy as np

from pipeline.errors import InputError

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


class PointTable(Mapping):
    """{point id: ObjectPoint} over arrays: ids (P,), xyz_m (P, 3), std_m (P, 3) (0 for a
    fixed coordinate), roles (P,)."""

    def __init__(self, ids, xyz_m, std_m, roles):
        self.ids = tuple(ids)
        self.xyz_m = np.asarray(xyz_m, float).reshape(-1, 3)
        self.std_m = np.asarray(std_m, float).reshape(-1, 3)
        self.roles = tuple(roles)
        self._index = None

    @classmethod
    def from_points(cls, points):
        """A PointTable of a {id: ObjectPoint} mapping."""
        if isinstance(points, PointTable):
            return points
        values = list(points.values())
        return cls(points.keys(), [[e.value for e in p.xyz] for p in values],
                   [[e.std for e in p.xyz] for p in values], [p.role for p in values])

    def __getitem__(self, pid):
        if self._index is None:
            self._index = {p: i for i, p in enumerate(self.ids)}
        i = self._index[pid]
        return ObjectPoint(tuple(Estimate(float(v), float(s))
                                 for v, s in zip(self.xyz_m[i], self.std_m[i])), self.roles[i])

    def __iter__(self):
        return iter(self.ids)

    def __len__(self):
        return len(self.ids)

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

    POINT_JSON = ('{"X":{"value":%r,"std":%r},"Y":{"value":%r,"std":%r},'
                  '"Z":{"value":%r,"std":%r},"role":%s}')

    def json_text(self):
        """json.dumps(self.to_json(), separators=(",", ":")), text for text (a float's repr
        is what the encoder writes), by one format per point: 5 x faster than building and
        encoding 25,000 nested dicts. ValueError for a non-finite value, as json.dumps."""
        rows = np.hstack([self.xyz_m, self.std_m])
        if not np.isfinite(rows).all():
            raise ValueError("Out of range float values are not JSON compliant")
        fmt, quote = self.POINT_JSON, encode_basestring_ascii
        parts = [f"{quote(pid)}:{fmt % (x, sx, y, sy, z, sz, quote(role))}"
                 for pid, (x, y, z, sx, sy, sz), role in zip(self.ids, rows.tolist(), self.roles)]
        return "{" + ",".join(parts) + "}"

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
