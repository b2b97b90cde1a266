"""Eccentricity correction of circular targets (`targets.eccentricity: auto`, docs/adjustment.md).

The detector measures the centre of a disc's image; the collinearity equations project the
disc's centre. After the bundle has converged, the offset between the two is computed for every
observation from the adjusted geometry (camera, orientation, adjusted point, the target's
normal from the local plane of the adjusted points, the configured diameter) through the camera
model (pipeline.camera.eccentricity), subtracted from the measured centres, and the block is
adjusted again from the converged solution, keeping its outlier decisions, until no
correction changes by more than TOL_PX (at most MAX_ROUNDS adjustments more; a large block
tests the CHECK_ROWS largest corrections; the target planes stay the first adjustment's).
Targets without a local plane (see target_planes) are left as measured: no normal, no
correction. Each rim is sampled as finely as its image's size needs (rim_samples). The
corrections scale with the square of the diameter, so the detector's disc sizes
(`diameter_px`) are compared with the images of discs of the configured one, and a mismatch
is a warning.
"""

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from pipeline import io
from pipeline.adjust.engine import adjust
from pipeline.adjust.target_planes import TargetNormals, target_normals
from pipeline.camera.eccentricity import disc_image_object_mm, mm_to_px_offset
from pipeline.camera.frames import rotation_matrix

TOL_PX = 1e-3
MAX_ROUNDS = 4
PLANE_TOL = 0.25  # planarity tolerance of the local target plane, in units of d
CHUNK = 8192      # observations per vectorised call
CHECK_ROWS = 4096  # corrections recomputed to test convergence in a large block
DIAMETER_TOLERANCE = 0.1  # warn when the disc images say a diameter this much off the config
# Rim samples per disc image (pipeline.camera.eccentricity): its centroid's error is about
# K D^2 / N^4 px for a disc image of D px (K <= 0.16 over the five models, incidences to
# their limits and tilts to 80 degrees; tests/camera/test_eccentricity.py), so a small disc
# image needs far fewer than a large one: each gets the fewest that keep it under RIM_TOL_PX.
RIM_SAMPLES = (16, 24, 32, 48, 64)
RIM_ERROR_K = 0.2  # K with a margin
RIM_TOL_PX = 2e-5  # a fiftieth of TOL_PX


@dataclass(frozen=True)
class EccentricityCorrection:
    """Corrections subtracted from the caller's observations (n, 2) px, zero where `corrected`
    is False (image or point not in the adjustment, no local plane, not imageable), and how
    they came about."""

    offsets_px: np.ndarray
    corrected: np.ndarray
    normals: dict         # {"plane": n, "none": n} targets with and without a local plane
    rounds: int           # adjustments with corrections
    change_px: float      # largest change of a correction after the last adjustment
    diameter_m: float     # targets.dot_diameter_m, which the corrections use
    measured_diameter_m: float | None  # what the detector's disc sizes say, where known

    def to_json(self):
        size = np.hypot(*self.offsets_px[self.corrected].T)
        return {"rms_px": float(np.sqrt(np.mean(size**2))) if len(size) else 0.0,
                "max_px": float(size.max()) if len(size) else 0.0,
                "n": int(self.corrected.sum()), "rounds": self.rounds,
                "last_change_px": self.change_px, "diameter_m": self.diameter_m,
                "measured_diameter_m": self.measured_diameter_m,
                "normals": dict(self.normals)}

    def warning(self):
        """A message when the discs' images say another diameter than the config."""
        d, measured = self.diameter_m, self.measured_diameter_m
        if measured is None or abs(measured / d - 1) <= DIAMETER_TOLERANCE:
            return None
        return (f"targets.dot_diameter_m is {d:g} m but the disc images measure "
                f"{measured:.3g} m: the eccentricity corrections scale with its square; set "
                "the printed diameter")


class Offsets(NamedTuple):
    offsets_px: np.ndarray  # (n, 2) centre of the disc's image minus the projected centre
    valid: np.ndarray       # (n,)
    diameter_px: np.ndarray  # (n,) area-equivalent diameter of the disc's image (0: invalid)
    normals: object         # the TargetNormals used


def enabled(targets, settings):
    """auto corrects bundles; a spatial resection is left as measured."""
    return targets.eccentricity == "auto" and settings.mode == "bundle"


def eccentricity_offsets(result, observations, diameter_m, normals=None, rows=None):
    """Offsets of io.Observations from the geometry of an AdjustmentResult. The normals (one
    per adjusted point, TargetNormals) come from target_normals unless given; `rows` limits
    the work to those observations (the others are invalid, offset 0)."""
    layout, state = result.layout, result.state
    image_index = {name: a for a, name in enumerate(layout.images)}
    point_index = {pid: p for p, pid in enumerate(layout.point_ids)}
    a = np.array([image_index.get(name, -1) for name in observations.images], int)
    p = np.array([point_index.get(pid, -1) for pid in observations.ids], int)
    known = np.flatnonzero((a >= 0) & (p >= 0))
    if rows is not None:
        known = np.intersect1d(known, rows)
    if normals is None:
        normals = target_normals(state.points, layout.obs_point,
                                 state.centre[layout.obs_image], PLANE_TOL * diameter_m,
                                 only=None if rows is None else p[known])
    exteriors = np.array([result.exterior(name) for name in layout.images]).reshape(-1, 6)
    rotations = rotation_matrix(exteriors[:, 3:])  # once an image, not once an observation
    offset_mm, area_mm2 = np.zeros((len(observations), 2)), np.zeros(len(observations))
    valid = np.zeros(len(observations), bool)
    pixel = result.camera_cfg.pixel_size_mm

    def discs(rows, samples):  # bounded memory: CHUNK x 64 rim points at a time
        step = CHUNK * RIM_SAMPLES[-1] // samples
        for s in range(0, len(rows), step):
            k = rows[s:s + step]
            offset_mm[k], area_mm2[k], valid[k] = disc_image_object_mm(
                result.camera_cfg.model, state.points[p[k]], normals.normal[p[k]],
                diameter_m / 2, exteriors[a[k]], state.params[a[k]], samples, rotations[a[k]])

    discs(known, RIM_SAMPLES[0])  # every disc image's size, then the larger ones again
    need = rim_samples(np.sqrt(4.0 * area_mm2[known] / np.pi) / pixel)
    for samples in RIM_SAMPLES[1:]:
        discs(known[need == samples], samples)
    valid[known] &= normals.from_plane[p[known]]
    offsets = np.where(valid[:, None], mm_to_px_offset(offset_mm, pixel), 0.0)
    return Offsets(offsets, valid, np.sqrt(4.0 * area_mm2 / np.pi) / pixel, normals)


def rim_samples(diameter_px):
    """(n,) rim samples for disc images of these area-equivalent diameters: the fewest of
    RIM_SAMPLES whose error RIM_ERROR_K D^2 / N^4 px stays under RIM_TOL_PX, at most the
    last (64: 1.6e-4 px at D = 250 px)."""
    error = RIM_ERROR_K * np.asarray(diameter_px, float)[:, None] ** 2 \
        / np.asarray(RIM_SAMPLES, float) ** 4
    fine = error <= RIM_TOL_PX
    fine[:, -1] = True
    return np.asarray(RIM_SAMPLES)[np.argmax(fine, axis=1)]


def measured_diameter_m(observations, offsets, diameter_m):
    """The disc diameter the detector's `diameter_px` column says (median ratio to the images
    of discs of `diameter_m`), or None without that column."""
    column = observations.extra.get("diameter_px")
    if column is None:
        return None
    measured = np.array([float(v) if v not in ("", None) else np.nan for v in column])
    ok = offsets.valid & np.isfinite(measured) & (offsets.diameter_px > 0)
    if not ok.any():
        return None
    return float(diameter_m * np.median(measured[ok] / offsets.diameter_px[ok]))


def corrected_observations(observations, offsets_px):
    """The observations with the corrections subtracted: projections of the disc centres."""
    return io.Observations(observations.images, observations.ids,
                           observations.uv_px - offsets_px, observations.sigma_px,
                           observations.extra)


def _readjust(observations, reference, camera, settings, previous, boards=None, flex=None):
    """The adjustment of corrected `observations`, started from the `previous` solution and
    keeping its outlier decisions: the observations data snooping removed there stay out
    (a correction of hundredths of a pixel does not make a gross error good), and snooping
    runs on only to test the corrected residuals of the rest, which it usually passes at
    the first look. `boards`, `flex` go to adjust() (rigid boards, board flex). The result
    is in terms of all of `observations` (n_input, used rows, outliers: the earlier ones
    first)."""
    out = set(previous.removed)
    keep = np.array([key not in out for key in zip(observations.images, observations.ids)],
                    bool)
    rows = np.flatnonzero(keep)
    result = adjust(observations.subset(keep), reference, camera, settings, initial=previous,
                    boards=boards, flex=flex)
    layout = dataclasses.replace(result.layout, obs_source=rows[result.layout.obs_source])
    warnings = list(dict.fromkeys(previous.warnings + result.warnings))
    return dataclasses.replace(result, layout=layout, n_input=len(observations),
                               outliers=previous.outliers + result.outliers,
                               warnings=warnings)


def adjust_with_eccentricity(observations, reference, camera, settings, diameter_m,
                             first=None, boards=None, flex=None):
    """(AdjustmentResult of the corrected observations, EccentricityCorrection); `first` is
    the converged adjustment of the measured ones (computed if not given). With rigid
    `boards` and board `flex` (as adjust() takes them: pipeline.boards.block) every
    adjustment has them, and `reference` places the boards' targets by their poses."""
    result = adjust(observations, reference, camera, settings, boards=boards, flex=flex) \
        if first is None else first
    applied = np.zeros((len(observations), 2))
    now = eccentricity_offsets(result, observations, diameter_m)
    # The target planes once, from the first adjustment: a round moves the points by far
    # less than the plane tolerance, and fitting the planes costs as much as the offsets.
    planes = dict(zip(result.point_ids, zip(now.normals.normal, now.normals.from_plane)))
    rounds, check = 0, None
    while True:
        rows = slice(None) if check is None else check
        change = float(np.abs(now.offsets_px[rows] - applied[rows]).max(initial=0.0))
        if (rounds and change < TOL_PX) or rounds == MAX_ROUNDS:
            break
        if check is not None:
            now = eccentricity_offsets(result, observations, diameter_m,
                                       _planes_of(result, planes))
        applied, used = now.offsets_px, now
        result = _readjust(corrected_observations(observations, applied), reference, camera,
                           settings, result, boards, flex)
        rounds += 1
        check = _check_rows(applied)
        now = eccentricity_offsets(result, observations, diameter_m,
                                   _planes_of(result, planes), rows=check)
    return result, EccentricityCorrection(
        applied, used.valid, used.normals.counts(), rounds, change, float(diameter_m),
        measured_diameter_m(observations, used, diameter_m))


def _planes_of(result, planes):
    """TargetNormals of the result's points from `planes` ({id: (normal, from_plane)}), or
    None (fit them again) where a point has none."""
    if not all(pid in planes for pid in result.point_ids):
        return None
    entries = [planes[pid] for pid in result.point_ids]
    return TargetNormals(np.array([n for n, _ in entries], float).reshape(-1, 3),
                         np.array([good for _, good in entries], bool))


def _check_rows(offsets_px):
    """The observations whose corrections the convergence test recomputes after a round: all
    of a small block; of a large one the CHECK_ROWS largest corrections. A round moves the
    geometry by a tiny relative amount, which changes each correction in proportion to its
    size: the largest corrections change most."""
    if len(offsets_px) <= 2 * CHECK_ROWS:
        return None
    size = np.hypot(*offsets_px.T)
    return np.sort(np.argpartition(-size, CHECK_ROWS)[:CHECK_ROWS])


def adjust_block(observations, reference, camera, settings, targets):
    """The adjustment of a run: (AdjustmentResult, EccentricityCorrection or None,
    the observations it adjusted). Corrected when `enabled(targets, settings)`."""
    if not enabled(targets, settings):
        return adjust(observations, reference, camera, settings), None, observations
    result, correction = adjust_with_eccentricity(observations, reference, camera, settings,
                                                  targets.dot_diameter_m)
    return result, correction, corrected_observations(observations, correction.offsets_px)


def with_eccentricity(result, correction):
    """The Results (pipeline.results) of an adjustment with its `eccentricity` entry and the
    diameter warning (docs/conventions.md, results.json)."""
    results = result.results()
    if correction is None:
        return results
    warning = correction.warning()
    return dataclasses.replace(results, eccentricity=correction.to_json(),
                               warnings=results.warnings + ((warning,) if warning else ()))
