"""Calibration without surveyed coordinates: bootstrap, free-network bundle, scale, points.

observations (coded targets identified by their markers) -> pipeline.orient.bootstrap start
values -> the self-calibrating bundle with datum free (inner constraints on those start
values) -> with discs that carry no id (uncoded targets), multi-image matching over the oriented
images (pipeline.match.multiview) and the bundle again with them -> the scale from
distances.csv, else "arbitrary" -> the determined coordinates with
their standard deviations as a reference.csv-form table (points.csv, role tie) that a later
run in the same room can use as its input.reference.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.adjust import eccentricity
from pipeline.adjust.engine import adjust
from pipeline.adjust.scale import apply_scale, scale_factor
from pipeline.camera import Camera
from pipeline.errors import InputError
from pipeline.io import Observations, Reference
from pipeline.match.multiview import Oriented, match_multiview
from pipeline.orient.bootstrap import bootstrap
from pipeline.results import Results

RMS_FLOOR_PX = 0.3  # the matching gate never narrower than match_gate x this


@dataclass(frozen=True)
class Unsurveyed:
    results: Results       # with survey: "scale", "bootstrap", "uncoded" (docs/unsurveyed.md)
    points: Reference      # points.csv
    result: object         # the AdjustmentResult (in the bootstrap's unit)
    bootstrap: object      # the pipeline.orient.bootstrap.Bootstrap
    observations: object   # the input plus the matched uncoded discs (observations.csv)
    adjusted: object       # those observations as adjusted (eccentricity-corrected if it was)


def _check_settings(settings):
    if settings.mode != "bundle":
        raise InputError("adjustment.mode resection needs input.reference (the object "
                         "coordinates); without a survey use mode bundle")
    if settings.datum != "free":
        raise InputError("adjustment.datum control needs input.reference (control points); "
                         "without a survey use datum free")


def points_table(results):
    """The adjusted points of a results.json dict as a Reference (role tie, sX..sZ their
    std)."""
    ids = tuple(results["points"])
    entries = [results["points"][p] for p in ids]
    xyz = np.array([[e[ax]["value"] for ax in "XYZ"] for e in entries]).reshape(-1, 3)
    std = np.array([[e[ax]["std"] for ax in "XYZ"] for e in entries]).reshape(-1, 3)
    # A zero std would read as a fixed control point; it cannot come from a free network.
    std = np.where(std > 0, std, np.nan)
    return Reference(ids, xyz, std, ("tie",) * len(ids))


def _oriented(result, camera_cfg):
    layout, state = result.layout, result.state
    camera = Camera(camera_cfg.model, camera_cfg.width_px, camera_cfg.height_px,
                    camera_cfg.pixel_size_mm)
    return Oriented(camera, layout.images, state.rotation, state.centre, state.params)


def _new_ids(count, taken):
    ids, k = [], 0
    while len(ids) < count:
        k += 1
        if f"u{k}" not in taken:
            ids.append(f"u{k}")
    return ids


def _with_matches(observations, unidentified, match):
    """The observations plus the matched discs under their new ids, and those ids' points."""
    rows = np.concatenate(match.groups)
    ids = _new_ids(len(match.groups), set(observations.ids))
    new_ids = np.repeat(ids, [len(g) for g in match.groups])
    keys = [k for k in observations.extra if k in unidentified.extra]
    extra = {k: list(observations.extra[k]) + [unidentified.extra[k][i] for i in rows]
             for k in keys}
    merged = Observations(observations.images + tuple(unidentified.images[i] for i in rows),
                          observations.ids + tuple(new_ids),
                          np.vstack([observations.uv_px, unidentified.uv_px[rows]]),
                          np.vstack([observations.sigma_px, unidentified.sigma_px[rows]]), extra)
    return merged, ids


def _match_uncoded(result, observations, unidentified, camera_cfg, gate_px):
    """(observations with matched uncoded discs, their start Reference, summary) or None."""
    block = _oriented(result, camera_cfg)
    index = {n: a for a, n in enumerate(block.images)}
    pick = np.array([n in index for n in unidentified.images], bool)
    disc = unidentified.subset(pick)
    match = match_multiview(block, [index[n] for n in disc.images], disc.uv_px, gate_px)
    summary = {"discs": len(unidentified), "identified_targets": len(match.groups),
               "identified_discs": int(sum(map(len, match.groups))),
               "ambiguous_rejected": match.n_ambiguous, "gate_px": gate_px}
    if not match.groups:
        return None, summary
    merged, ids = _with_matches(observations, disc, match)
    coded = Reference(result.point_ids, result.points_m,
                      np.full((len(result.point_ids), 3), np.nan), ("tie",) * len(result.point_ids))
    start = Reference(coded.ids + tuple(ids), np.vstack([coded.xyz_m, match.points]),
                      np.full((len(coded.ids) + len(ids), 3), np.nan),
                      ("tie",) * (len(coded.ids) + len(ids)))
    return (merged, start), summary


def _scaled(reference, factor):
    return Reference(reference.ids, reference.xyz_m * factor, reference.sigma_m, reference.roles)


def adjust_unsurveyed(observations, camera_cfg, settings, distances=None, rng=None,
                      unidentified=None, match_gate=4.0, targets=None):
    """Unsurveyed result of io.Observations with the nominal config.CameraConfig `camera_cfg`,
    config.AdjustmentConfig `settings` and optional io.Distances. `unidentified` (observations
    form, provisional ids) are discs without id: after the coded block is adjusted they are
    matched over its oriented images with a gate of match_gate x the residual RMS (floored),
    and the block adjusted again with them. With config.TargetsConfig `targets` the final
    adjustment corrects the eccentricity of the discs (pipeline.adjust.eccentricity); that
    needs the scale, so only with distances (the block is then adjusted in metres)."""
    _check_settings(settings)
    boot = bootstrap(observations, camera_cfg, rng=rng)
    camera = dataclasses.replace(camera_cfg, c_mm=boot.c_mm)
    result = adjust(observations, boot.reference, camera, settings)
    uncoded, start = None, boot.reference
    if unidentified is not None and len(unidentified):
        rms = float(np.sqrt(np.mean(np.sum(result.residuals_px**2, axis=1))))
        found, uncoded = _match_uncoded(result, observations, unidentified, camera_cfg,
                                        match_gate * max(rms, RMS_FLOOR_PX))
        if found is not None:
            observations, start = found
    correct = targets is not None and eccentricity.enabled(targets, settings)
    warning = None
    if correct and distances is None:
        correct = False
        warning = ("eccentricity not corrected: without input.distances the scale is "
                   "arbitrary, and the correction needs the targets' size in the block's unit")
    correction, adjusted = None, observations
    if correct:  # in metres, so that targets.dot_diameter_m means what it says
        factor = scale_factor(result.to_json(), distances)[0]
        result, correction, adjusted = eccentricity.adjust_block(
            observations, _scaled(start, factor), camera, settings, targets)
    elif start is not boot.reference:
        result = adjust(observations, start, camera, settings, initial=result)
    typed = eccentricity.with_eccentricity(result, correction)
    if warning:
        typed = dataclasses.replace(typed, warnings=typed.warnings + (warning,))
    data = typed.to_json()
    # Check points against start values of our own making would compare nothing.
    data.pop("check_points", None)
    data["bootstrap"] = {"pair": list(boot.pair), "c_mm": boot.c_mm,
                         "images_left_out": list(boot.left_out),
                         "rays_rejected": len(boot.rejected)}
    if uncoded is not None:
        data["uncoded"] = uncoded
    data = apply_scale(data, distances)
    # Back to the typed Results; the residuals (pixels) do not change under the scale.
    results = dataclasses.replace(Results.from_json(data, "unsurveyed results"),
                                  residual_table=typed.residual_table)
    return Unsurveyed(results, points_table(data), result, boot, observations, adjusted)
