"""Eccentricity correction of circular targets (`targets.eccentricity: auto`, docs/adjustment.md).

The detector measures the centre of a disc's image; the collinearity equations project the
disc's centre. After the bundle has converged, the offset between the two is computed for every
observation from the adjusted geometry (camera, orientation, adjusted point, the target's
normal from the local plane of the adjusted points, the configured diameter) through the camera
model (pipeline.camera.eccentricity), subtracted from the measured centres, and the block is
adjusted again from the converged solution, until no correction changes by more than
TOL_PX (at most MAX_ROUNDS adjustments more). Targets without a local plane (see
target_planes) are left as measured: no normal, no correction.
"""

from dataclasses import dataclass

import numpy as np

from pipeline import io
from pipeline.adjust.engine import adjust
from pipeline.adjust.target_planes import target_normals
from pipeline.camera.eccentricity import eccentricity_object_mm, mm_to_px_offset

TOL_PX = 1e-3
MAX_ROUNDS = 4
PLANE_TOL = 0.25  # planarity tolerance of the local target plane, in units of d
CHUNK = 8192      # observations per vectorised call


@dataclass(frozen=True)
class EccentricityCorrection:
    """Corrections subtracted from the caller's observations (n, 2) px, zero where `corrected`
    is False (image or point not in the adjustment, or not imageable), and how they came."""

    offsets_px: np.ndarray
    corrected: np.ndarray
    normals: dict         # {"plane": n, "none": n} targets with and without a local plane
    rounds: int           # adjustments with corrections
    change_px: float      # largest change of a correction after the last adjustment
    diameter_m: float

    def to_json(self):
        size = np.hypot(*self.offsets_px[self.corrected].T)
        return {"rms_px": float(np.sqrt(np.mean(size**2))) if len(size) else 0.0,
                "max_px": float(size.max()) if len(size) else 0.0,
                "n": int(self.corrected.sum()), "rounds": self.rounds,
                "last_change_px": self.change_px, "diameter_m": self.diameter_m,
                "normals": dict(self.normals)}


def enabled(targets, settings):
    """auto corrects bundles; a spatial resection is left as measured."""
    return targets.eccentricity == "auto" and settings.mode == "bundle"


def eccentricity_offsets(result, observations, diameter_m, normals=None):
    """(offsets (n, 2) px, valid (n,), TargetNormals) of io.Observations from the geometry of
    an AdjustmentResult: centre of the disc image minus the projected disc centre. The
    normals (one per adjusted point) come from target_normals unless given."""
    layout, state = result.layout, result.state
    if normals is None:
        normals = target_normals(state.points, layout.obs_point,
                                 state.centre[layout.obs_image], PLANE_TOL * diameter_m)
    image_index = {name: a for a, name in enumerate(layout.images)}
    point_index = {pid: p for p, pid in enumerate(layout.point_ids)}
    a = np.array([image_index.get(name, -1) for name in observations.images], int)
    p = np.array([point_index.get(pid, -1) for pid in observations.ids], int)
    known = (a >= 0) & (p >= 0)
    a, p = a[known], p[known]
    exteriors = np.array([result.exterior(name) for name in layout.images]).reshape(-1, 6)
    offset_mm, ok = np.zeros((len(p), 2)), np.zeros(len(p), bool)
    for s in range(0, len(p), CHUNK):  # bounded memory: CHUNK x 64 rim points at a time
        k = slice(s, s + CHUNK)
        offset_mm[k], ok[k] = eccentricity_object_mm(
            result.camera_cfg.model, state.points[p[k]], normals.normal[p[k]], diameter_m / 2,
            exteriors[a[k]], state.params[a[k]])
    offsets = np.zeros((len(observations), 2))
    valid = np.zeros(len(observations), bool)
    offsets[known] = mm_to_px_offset(offset_mm, result.camera_cfg.pixel_size_mm)
    valid[known] = ok & normals.from_plane[p]
    return np.where(valid[:, None], offsets, 0.0), valid, normals


def corrected_observations(observations, offsets_px):
    """The observations with the corrections subtracted: projections of the disc centres."""
    return io.Observations(observations.images, observations.ids,
                           observations.uv_px - offsets_px, observations.sigma_px,
                           observations.extra)


def adjust_with_eccentricity(observations, reference, camera, settings, diameter_m,
                             first=None):
    """(AdjustmentResult of the corrected observations, EccentricityCorrection); `first` is
    the converged adjustment of the measured ones (computed if not given)."""
    result = adjust(observations, reference, camera, settings) if first is None else first
    applied = np.zeros((len(observations), 2))
    rounds = 0
    while True:
        offsets, valid, normals = eccentricity_offsets(result, observations, diameter_m)
        change = float(np.abs(offsets - applied).max()) if len(offsets) else 0.0
        if (rounds and change < TOL_PX) or rounds == MAX_ROUNDS:
            break
        applied, corrected = offsets, valid
        result = adjust(corrected_observations(observations, applied), reference, camera,
                        settings, initial=result)
        rounds += 1
    return result, EccentricityCorrection(applied, corrected, normals.counts(), rounds, change,
                                          float(diameter_m))


def adjust_block(observations, reference, camera, settings, targets):
    """The adjustment of a run: (AdjustmentResult, EccentricityCorrection or None,
    the observations it adjusted). Corrected when `enabled(targets, settings)`."""
    if not enabled(targets, settings):
        return adjust(observations, reference, camera, settings), None, observations
    result, correction = adjust_with_eccentricity(observations, reference, camera, settings,
                                                  targets.dot_diameter_m)
    return result, correction, corrected_observations(observations, correction.offsets_px)


def results_json(result, correction):
    """results.json of an adjustment with its `eccentricity` entry (SPEC section 3)."""
    out = result.to_json()
    if correction is not None:
        out["eccentricity"] = correction.to_json()
    return out
