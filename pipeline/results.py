"""results.json: the typed, read-only results of an adjustment and its one codec.

`Results.to_json()` is the results.json dict of docs/conventions.md (results.json), key for
key; `Results.from_json(data, where)` reads one back strictly: a missing key or a value of the
wrong kind is an InputError naming the file and the key. The adjustment (pipeline.adjust)
builds a Results; the report, compare, exports and rectify read one.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from pipeline import io
from pipeline.camera import EXTERIOR_NAMES, PARAM_NAMES, Camera, gon_to_rad, object_to_camera
from pipeline.errors import InputError
from pipeline.results_points import XYZ, Estimate, ObjectPoint, PointOffsets, PointTable
from pipeline.results_points import need as _need
from pipeline.results_points import number as _number

__all__ = ["XYZ", "Estimate", "ObjectPoint", "PointOffsets", "PointTable", "ResidualTable",
           "Results", "Sensor", "read", "write", "write_points"]
PARAMETER = "camera parameter"


def _mapping(data, key, where):
    value = _need(data, key, where)
    if not isinstance(value, dict):
        raise InputError(f"{where}.{key}: expected a JSON object")
    return value


def _list(data, key, where):
    value = _need(data, key, where)
    if not isinstance(value, list):
        raise InputError(f"{where}.{key}: expected a JSON list")
    return value


def _estimates(data, names, what, where, required=True):
    """{name: Estimate} of the `names` present in `data` (all of them when required)."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a JSON object")
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise InputError(f"{where}: unknown {what}(s) {unknown}; valid: {', '.join(names)}")
    missing = [n for n in names if n not in data] if required else []
    if missing:
        raise InputError(f"{where}: {what} {missing[0]!r} missing; give all of "
                         f"{', '.join(names)}")
    return {n: Estimate.from_json(data[n], f"{where}.{n}") for n in names if n in data}


def _estimates_json(entries):
    return {name: e.to_json() for name, e in entries.items()}


@dataclass(frozen=True)
class Sensor:
    model: str
    width_px: int
    height_px: int
    pixel_size_mm: float

    def to_json(self):
        return {"model": self.model, "width_px": self.width_px, "height_px": self.height_px,
                "pixel_size_mm": self.pixel_size_mm}

    @classmethod
    def from_json(cls, data, where):
        size = [_number(_need(data, k, where), f"{where}.{k}") for k in ("width_px", "height_px")]
        if any(float(n) != int(n) or n < 1 for n in size):
            raise InputError(f"{where}: width_px and height_px must be positive integers")
        return cls(_need(data, "model", where), *size,
                   _number(_need(data, "pixel_size_mm", where), f"{where}.pixel_size_mm"))


class ResidualTable:
    """The image residuals of the used observations (not in results.json): uv_px (N, 2)
    measured, residual_px (N, 2) measured - computed, and the image name and point id of
    each, as indices into `image_names` and `point_ids` (the (N,) tuples `images` and `ids`
    are made when asked for: a run without a report does without 180,000 lookups)."""

    def __init__(self, image_names, image_index, point_ids, point_index, uv_px, residual_px):
        self.uv_px, self.residual_px = uv_px, residual_px
        self._image_names, self._image_index = tuple(image_names), np.asarray(image_index)
        self._point_ids, self._point_index = tuple(point_ids), np.asarray(point_index)

    @cached_property
    def images(self):
        return tuple(map(self._image_names.__getitem__, self._image_index.tolist()))

    @cached_property
    def ids(self):
        return tuple(map(self._point_ids.__getitem__, self._point_index.tolist()))


# Keys of results.json in the order they are written. Optional: max_incidence_deg (the
# calibrated field; exports fall back to the adjusted points without it), check_points and
# eccentricity (the corrections applied, pipeline.adjust.eccentricity).
SCALARS = ("model", "mode", "interior_mode", "converged", "iterations", "sigma0_px",
           "n_observations", "n_unknowns", "redundancy")
TAIL = ("datum", "residuals", "n_image_points", "max_incidence_deg", "sigma_px_apriori",
        "variance_factor", "warnings")
# Optional keys of a run without a survey (docs/unsurveyed.md), kept in Results.survey.
SURVEY = ("scale", "scale_factor", "distances", "bootstrap", "uncoded", "boards")


@dataclass(frozen=True)
class Results:
    model: str
    mode: str
    interior_mode: str
    converged: bool
    iterations: int
    sigma0_px: float
    n_observations: int
    n_unknowns: int
    redundancy: int
    interior_common: dict         # {parameter: Estimate}
    interior_per_image: dict      # {image: {parameter: Estimate}}
    images: dict                  # {image: {exterior name: Estimate}} m and gon
    points: PointTable            # {point id: ObjectPoint}; a dict is converted
    object_precision_rms_mm: dict  # {X, Y, Z: float}
    correlations: tuple           # ({"a", "b", "r"}, ...) strongest first
    outliers: tuple               # ({"image", "id", "normalized_residual"}, ...)
    camera: Sensor
    parameters_estimated: tuple
    datum: str
    residuals: dict               # {"rms_px", "max_px"}
    n_image_points: int
    max_incidence_deg: float | None
    sigma_px_apriori: float
    variance_factor: float
    warnings: tuple
    check_points: dict | None = None
    eccentricity: dict | None = None  # {"rms_px", "max_px", "n", ...} of the corrections
    # The covariance fisheye uncertainty needs (pipeline/adjust/covariance_json.py,
    # docs/uncertainty.md); None in a results.json written before it existed.
    covariance: dict | None = None
    survey: dict = field(default_factory=dict)  # SURVEY keys present (run without a survey)
    residual_table: ResidualTable | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "points", PointTable.from_points(self.points))

    def to_json(self, tables=True):
        """The results.json object; with tables False, "points" and check_points.points
        hold their tables (PointTable, PointOffsets), which results.write encodes itself."""
        out = {k: getattr(self, k) for k in SCALARS}
        out.update({
            "interior": {"common": _estimates_json(self.interior_common),
                         "per_image": {image: _estimates_json(e)
                                       for image, e in self.interior_per_image.items()}},
            "images": {image: _estimates_json(e) for image, e in self.images.items()},
            "points": self.points.to_json() if tables else self.points,
            "object_precision_rms_mm": dict(self.object_precision_rms_mm),
            "correlations": [dict(c) for c in self.correlations],
            "outliers": [dict(o) for o in self.outliers],
            "camera": self.camera.to_json(),
            "parameters_estimated": list(self.parameters_estimated),
        })
        out.update({k: getattr(self, k) for k in TAIL
                    if k != "max_incidence_deg" or self.max_incidence_deg is not None})
        out["residuals"], out["warnings"] = dict(self.residuals), list(self.warnings)
        if self.check_points is not None:
            out["check_points"] = _check_points_json(self.check_points) if tables \
                else self.check_points
        if self.eccentricity is not None:
            out["eccentricity"] = self.eccentricity
        if self.covariance is not None:
            out["covariance"] = self.covariance
        out.update(self.survey)
        return out

    @classmethod
    def from_json(cls, data, where="results.json"):
        interior = _mapping(data, "interior", where)
        per_image = _mapping(interior, "per_image", f"{where}: interior")
        return cls(
            **{k: _need(data, k, where) for k in SCALARS + TAIL
               if k not in ("max_incidence_deg", "warnings")},
            max_incidence_deg=data.get("max_incidence_deg"),
            warnings=tuple(_list(data, "warnings", where)),
            interior_common=_estimates(_need(interior, "common", f"{where}: interior"),
                                       PARAM_NAMES, PARAMETER, f"{where}: interior.common"),
            interior_per_image={image: _estimates(e, PARAM_NAMES, PARAMETER,
                                                  f"{where}: interior.per_image.{image}", False)
                                for image, e in per_image.items()},
            images={image: _estimates(e, EXTERIOR_NAMES, "exterior orientation element",
                                      f"{where}: images.{image}")
                    for image, e in _mapping(data, "images", where).items()},
            points=PointTable.from_json(_mapping(data, "points", where), f"{where}: points"),
            object_precision_rms_mm=_mapping(data, "object_precision_rms_mm", where),
            correlations=tuple(_list(data, "correlations", where)),
            outliers=tuple(_list(data, "outliers", where)),
            camera=Sensor.from_json(_mapping(data, "camera", where), f"{where}: camera"),
            parameters_estimated=tuple(_list(data, "parameters_estimated", where)),
            check_points=data.get("check_points"),  # optional: only with check points
            eccentricity=data.get("eccentricity"),  # optional: only when corrected
            covariance=data.get("covariance"),  # optional: checked where it is used
            survey={k: data[k] for k in SURVEY if k in data},
        )

    # -- array views for the stages that compute with the results --

    def camera_params(self, image=None):
        """(10,) parameters of `image` (its per-image values override the common ones)."""
        values = {**self.interior_common, **self.interior_per_image.get(image, {})}
        return np.array([values[n].value if n in values else 0.0 for n in PARAM_NAMES], float)

    def camera_model(self, image=None):
        """The calibrated Camera of `image` (or the common one)."""
        s = self.camera
        return Camera(s.model, int(s.width_px), int(s.height_px), float(s.pixel_size_mm),
                      self.camera_params(image))

    def exterior(self, image):
        """(6,) exterior orientation of `image` in metres and radians."""
        values = np.array([self.images[image][n].value for n in EXTERIOR_NAMES], float)
        values[3:] = gon_to_rad(values[3:])
        return values

    def point_arrays(self):
        """(ids, xyz (N, 3) m, std (N, 3) m, roles) of the adjusted object points."""
        return self.points.arrays()

    def removed(self):
        """{(image, id)} of the observations removed as outliers."""
        return {(o["image"], o["id"]) for o in self.outliers}

    def parameter_rows(self, image=None):
        """(name, value, std, estimated) for the camera parameters of `image`."""
        source = {**self.interior_common, **self.interior_per_image.get(image, {})}
        return [(n, source[n].value, source[n].std, source[n].std > 0)
                for n in PARAM_NAMES if n in source]

    def observation_rays(self, observations):
        """Geometry of the observations whose image and point the results hold.

        Returns (known (N,) mask over the observations, camera-frame points (M, 3), camera
        parameters (M, 10)) for the M known ones, in observation order.
        """
        ids, xyz, _, _ = self.point_arrays()
        index = {pid: i for i, pid in enumerate(ids)}
        known = np.array([img in self.images and pid in index
                          for img, pid in zip(observations.images, observations.ids)], bool)
        names = [img for img, k in zip(observations.images, known) if k]
        point_idx = [index[pid] for pid, k in zip(observations.ids, known) if k]
        exteriors = {name: self.exterior(name) for name in self.images}
        params = {name: self.camera_params(name) for name in self.images}
        ext = np.array([exteriors[n] for n in names], float).reshape(-1, 6)
        p_cam = object_to_camera(xyz[point_idx].reshape(-1, 3), ext)
        return known, p_cam, np.array([params[n] for n in names], float).reshape(-1, 10)


def _check_points_json(check):
    """check_points with a PointOffsets table as the dict of results.json."""
    if isinstance(check.get("points"), PointOffsets):
        return {**check, "points": check["points"].to_json()}
    return check


def read(path):
    """The Results of a results.json file (InputError naming the file and a missing key)."""
    return Results.from_json(io.read_json(path), str(path))


def write(path, results):
    """results.json, written atomically; compact (no indentation: the C JSON encoder, about
    20 x faster than an indented dump for 25,000 points), the tables of points and check
    point offsets formatted by their json_text (the same text, without 100,000 dicts)."""
    texts = []

    def table_text(table):  # the encoder calls it for the tables, which are no dicts
        if not isinstance(table, (PointTable, PointOffsets)):
            raise TypeError(f"Object of type {type(table).__name__} is not JSON serializable")
        texts.append(table.json_text())
        return f"\0table {len(texts) - 1}\0"

    text = io.json_text(results.to_json(tables=False), default=table_text)
    for i, table in enumerate(texts):
        text = text.replace(io.json_text(f"\0table {i}\0"), table, 1)
    io.atomic_write(path, lambda h: h.write(text))


def write_points(path, results):
    """points.csv: the adjusted object points in the reference.csv form (docs/conventions.md),
    so that a later calibration in the same room can use them as its reference.csv."""
    points = results.points
    io.write_points(path, *points.arrays(), columns=points.float_columns())
