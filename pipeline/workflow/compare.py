"""The paper's validation: every model x parameter set for resection and bundle (Tables 1-6).

One adjustment per (adjustment, model, parameter set); a failure is a row marked not
converged, never an abort. All of them see the same observations: data snooping is off here
(a deficient model would otherwise discard the very residuals that show its deficiency);
gross errors are removed beforehand by the run's own adjustment (`without_outliers`), and
with `targets.eccentricity: auto` they see its eccentricity-corrected observations: the
corrections come from the geometry of the configured adjustment, the best at hand, rather than
from each deficient model's own.
Central perspective sees only points under 90 degrees: its
observations are filtered by the incidence angles of a fisheye bundle of the same block.
"""

import dataclasses
import logging
import math

import numpy as np

from pipeline.camera import MODEL_NAMES, incidence_angle
from pipeline.errors import ConvergenceError, InputError
from pipeline.workflow.progress import Progress

log = logging.getLogger(__name__)

PARAMETER_SETS = {
    "io": ("c", "x0", "y0"),
    "+A": ("c", "x0", "y0", "A1", "A2", "A3"),
    "+B": ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2"),
    "+C": ("c", "x0", "y0", "A1", "A2", "A3", "B1", "B2", "C1", "C2"),
}
# Deficient models (orthographic and perspective without A) need ~100 LM iterations.
MIN_ITERATIONS = 300
ADJUSTMENTS = {  # name: (mode, interior)
    "resection": ("resection", "common"),
    "bundle": ("bundle", "common"),
    "bundle_per_image": ("bundle", "per_image"),
}


@dataclasses.dataclass(frozen=True)
class CompareOutcome:
    rows: list            # comparison.csv rows as dicts (docs/conventions.md)
    results: dict         # {(adjustment, model, parameter_set): Results} of converged runs
    diff_maps: dict = dataclasses.field(default_factory=dict)  # same keys: DiffMap from the best


def _row(adjustment, model, pset, results):
    converged = bool(results and results.converged)
    row = {"adjustment": adjustment, "model": model, "parameter_set": pset,
           "sigma0_px": float(results.sigma0_px) if converged else math.nan,
           "converged": converged}
    rms = results.object_precision_rms_mm if results else {}
    # A resection estimates no object points: its RMS columns stay empty.
    with_points = converged and adjustment != "resection"
    for axis in "XYZ":
        row[f"rms_{axis}_mm"] = float(rms[axis]) if with_points and axis in rms else math.nan
    return row


def below_90_degrees(observations, results):
    """Mask of observations whose ray, in a fisheye result of the block, is under 90 degrees."""
    known, p_cam, _ = results.observation_rays(observations)
    keep = np.zeros(len(observations), dtype=bool)
    keep[known] = np.degrees(incidence_angle(p_cam)) < 90.0
    return keep


def without_outliers(observations, results):
    """The observations less those the Results list as removed by data snooping."""
    removed = results.removed()
    keep = [(img, pid) not in removed for img, pid in zip(observations.images, observations.ids)]
    return observations.subset(np.array(keep, dtype=bool))


def _single_image(observations, image):
    images = observations.image_names()
    if not images:
        raise InputError("no observations to compare")
    name = image or images[0]
    if name not in images:
        raise InputError(f"compare: resection image {name!r} is not among the observed images "
                         f"({', '.join(images[:5])}...)")
    return observations.subset(np.array(observations.images) == name), name


def run_comparison(observations, reference, camera_cfg, adjustment_cfg, adjust,
                   models=MODEL_NAMES, adjustments=tuple(ADJUSTMENTS), resection_image=""):
    """All comparison adjustments; `adjust(obs, ref, camera_cfg, adjustment_cfg) -> Results`.

    Fisheye models run first so their bundle gives the incidence angles that restrict the
    central perspective to rays under 90 degrees.
    """
    jobs = [(a, m, p) for a in adjustments for m in models for p in PARAMETER_SETS]
    jobs.sort(key=lambda job: job[1] == "perspective")  # stable: fisheye bundles come first
    progress = Progress(len(jobs), "compare")
    rows, kept, reference_result = [], {}, None
    resection_obs, resection_name = _single_image(observations, resection_image)
    for adjustment, model, pset in jobs:
        mode, interior = ADJUSTMENTS[adjustment]
        obs = resection_obs if mode == "resection" else observations
        if model == "perspective" and reference_result is not None:
            obs = obs.subset(below_90_degrees(obs, reference_result))
        settings = dataclasses.replace(adjustment_cfg, mode=mode, interior=interior,
                                       parameters=PARAMETER_SETS[pset], outlier_rejection=False,
                                       max_iterations=max(adjustment_cfg.max_iterations,
                                                          MIN_ITERATIONS),
                                       datum="control" if mode == "resection"
                                       else adjustment_cfg.datum)
        camera = dataclasses.replace(camera_cfg, model=model)
        try:
            results = adjust(obs, reference, camera, settings)
        except (ConvergenceError, InputError) as exc:
            log.warning("compare %s %s %s: %s", adjustment, model, pset, exc)
            results = None
        rows.append(_row(adjustment, model, pset, results))
        if results and results.converged:
            kept[(adjustment, model, pset)] = results
            if (adjustment == "bundle" and model != "perspective"
                    and (reference_result is None or pset == "+A")):
                reference_result = results
        progress.step(f"{adjustment} {model} {pset}")
    order_key = {a: i for i, a in enumerate(ADJUSTMENTS)}
    rows.sort(key=lambda r: (order_key[r["adjustment"]], MODEL_NAMES.index(r["model"]),
                             list(PARAMETER_SETS).index(r["parameter_set"])))
    return CompareOutcome(rows, kept), resection_name
