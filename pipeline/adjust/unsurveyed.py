"""Calibration without surveyed coordinates: bootstrap, free-network bundle, scale, points.

observations (coded targets identified by their markers) -> pipeline.orient.bootstrap start
values -> the self-calibrating bundle with datum free (inner constraints on those start
values) -> the scale from distances.csv, else "arbitrary" -> the determined coordinates with
their standard deviations as a reference.csv-form table (points.csv, role tie) that a later
run in the same room can use as its input.reference.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.adjust.engine import adjust
from pipeline.adjust.scale import apply_scale
from pipeline.errors import InputError
from pipeline.io import Reference
from pipeline.orient.bootstrap import bootstrap


@dataclass(frozen=True)
class Unsurveyed:
    results: dict          # results.json, with "scale" and "bootstrap"
    points: Reference      # points.csv
    result: object         # the AdjustmentResult (in the bootstrap's unit)
    bootstrap: object      # the pipeline.orient.bootstrap.Bootstrap


def _check_settings(settings):
    if settings.mode != "bundle":
        raise InputError("adjustment.mode resection needs input.reference (the object "
                         "coordinates); without a survey use mode bundle")
    if settings.datum != "free":
        raise InputError("adjustment.datum control needs input.reference (control points); "
                         "without a survey use datum free")


def points_table(results):
    """The adjusted points of results.json as a Reference (role tie, sX..sZ their std)."""
    ids = tuple(results["points"])
    entries = [results["points"][p] for p in ids]
    xyz = np.array([[e[ax]["value"] for ax in "XYZ"] for e in entries]).reshape(-1, 3)
    std = np.array([[e[ax]["std"] for ax in "XYZ"] for e in entries]).reshape(-1, 3)
    # A zero std would read as a fixed control point; it cannot come from a free network.
    std = np.where(std > 0, std, np.nan)
    return Reference(ids, xyz, std, ("tie",) * len(ids))


def adjust_unsurveyed(observations, camera_cfg, settings, distances=None, rng=None):
    """Unsurveyed result of io.Observations with the nominal config.CameraConfig `camera_cfg`,
    config.AdjustmentConfig `settings` and optional io.Distances."""
    _check_settings(settings)
    boot = bootstrap(observations, camera_cfg, rng=rng)
    camera = dataclasses.replace(camera_cfg, c_mm=boot.c_mm)
    result = adjust(observations, boot.reference, camera, settings)
    results = result.to_json()
    # Check points against start values of our own making would compare nothing.
    results.pop("check_points", None)
    results["bootstrap"] = {"pair": list(boot.pair), "c_mm": boot.c_mm,
                            "images_left_out": list(boot.left_out),
                            "rays_rejected": len(boot.rejected)}
    results = apply_scale(results, distances)
    return Unsurveyed(results, points_table(results), result, boot)
