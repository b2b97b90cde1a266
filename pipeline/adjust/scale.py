"""Scale of a free network from taped distances (distances.csv), applied to results.json.

Without a survey the bundle's datum is the inner constraints on bootstrapped start values in
an arbitrary unit. One or more distances l_i between targets fix the scale by weighted least
squares on l_i = s d_i (d_i the adjusted distance):

    s = sum(w l d) / sum(w d^2),   w = 1 / (sd_i^2 + s^2 var(d_i)),   var(s) = 1 / sum(w d^2)

with sd_i the distance's standard deviation (DEFAULT_SD_M where distances.csv gives none) and
var(d_i) from the adjusted points' standard deviations (their correlations are not in
results.json and are neglected). Every length of the result is multiplied by s: object points
and projection centres with their standard deviations, the object precision RMS, and the
mean-pose translations of the covariance (pipeline/adjust/covariance_json.py). Angles,
camera parameters and pixel figures do not change under a scale.
"""

import numpy as np

from pipeline.errors import InputError

DEFAULT_SD_M = 0.001  # a taped distance without sd_m: 1 mm
LENGTH_KEYS = ("X0", "Y0", "Z0")


def _coordinates(results, ids):
    points = results["points"]
    xyz = np.array([[points[p][ax]["value"] for ax in "XYZ"] for p in ids])
    std = np.array([[points[p][ax]["std"] for ax in "XYZ"] for p in ids])
    return xyz, std


def check_ids(distances, observed):
    """InputError for a distance naming a target that is not in the result."""
    for a, b, line in zip(distances.id1, distances.id2, distances.line):
        for pid in (a, b):
            if pid not in observed:
                raise InputError(f"{distances.path}:{line}: id {pid!r} is not a target of the "
                                 "block (not observed in two images, or removed as an "
                                 "outlier); fix the id or remove the line")


def scale_factor(results, distances):
    """(s, std of s, per-distance rows) from the adjusted points of `results`."""
    check_ids(distances, results["points"])
    p1, s1 = _coordinates(results, distances.id1)
    p2, s2 = _coordinates(results, distances.id2)
    diff = p2 - p1
    d = np.linalg.norm(diff, axis=1)
    if (d <= 0).any():
        k = int(np.flatnonzero(d <= 0)[0])
        raise InputError(f"{distances.path}:{distances.line[k]}: the two targets coincide in "
                         "the adjustment")
    unit = diff / d[:, None]
    var_d = ((s1**2 + s2**2) * unit**2).sum(1)
    sd = np.where(np.isfinite(distances.sd_m), distances.sd_m, DEFAULT_SD_M)
    l = distances.distance_m
    s = float((l * d).sum() / (d * d).sum())
    for _ in range(3):  # the weights depend on s through var(d) only weakly
        w = 1.0 / (sd**2 + s**2 * var_d)
        s = float((w * l * d).sum() / (w * d * d).sum())
    std = float(1.0 / np.sqrt((w * d * d).sum()))
    rows = [{"id1": a, "id2": b, "distance_m": float(li), "adjusted_m": float(s * di),
             "residual_mm": float((li - s * di) * 1000.0)}
            for a, b, li, di in zip(distances.id1, distances.id2, l, d)]
    return s, std, rows


def _scaled_entry(entry, s):
    return {**entry, "value": entry["value"] * s, "std": entry["std"] * s}


def apply_scale(results, distances=None):
    """results.json with `"scale"`: "arbitrary" (no distances) or "distances" with the factor
    applied to every length (see the module docstring)."""
    out = dict(results)
    if distances is None or not len(distances):
        out["scale"] = "arbitrary"
        return out
    s, std, rows = scale_factor(results, distances)
    out["points"] = {pid: {k: _scaled_entry(v, s) if k in "XYZ" else v for k, v in p.items()}
                     for pid, p in results["points"].items()}
    out["images"] = {name: {k: _scaled_entry(v, s) if k in LENGTH_KEYS else v
                            for k, v in ext.items()}
                     for name, ext in results["images"].items()}
    out["object_precision_rms_mm"] = {k: v * s for k, v in
                                      results["object_precision_rms_mm"].items()}
    if results.get("covariance"):  # the mean-pose translations t_x..t_z are lengths too
        cov = results["covariance"]
        k = np.array([lab.startswith("t_") for lab in cov["labels"]], bool)
        factor = np.where(k, s, 1.0)
        matrix = np.asarray(cov["matrix"], float) * factor[:, None] * factor[None]
        out["covariance"] = {**cov, "matrix": [[float(x) for x in row] for row in matrix]}
    out["scale"] = "distances"
    out["scale_factor"] = {"value": s, "std": std}
    out["distances"] = rows
    return out
