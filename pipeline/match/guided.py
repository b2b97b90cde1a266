"""Guided measurement (config input.approximate): approximate image positions with ids replace
identification. Each listed target is measured near its position and keeps its id."""

from dataclasses import dataclass

import numpy as np

from pipeline.detect.detector import quality_reason, to_detection
from pipeline.detect.ellipse import fit_disc, shape_from_axes


@dataclass
class Guided:
    """Measured (id, Detection) pairs and (id, reason) for listed targets not found."""

    found: list
    missing: list


def guide(detections, approx_ids, approx_uv, image, valid, cfg):
    """Measure each listed target: the accepted detection within `cfg.guide_gate_px` of its
    approximate position, else a disc fit started there; `image` is the linear green image,
    `valid` its sample mask or None."""
    uv_det = detections.uv_px
    approx_uv = np.asarray(approx_uv, float).reshape(-1, 2)
    gate = cfg.guide_gate_px
    diam = [d.diameter_px for d in detections.accepted]
    start_d = float(np.median(diam)) if diam else 10.0
    found, missing, used = [], [], set()
    for pid, uv in zip(approx_ids, approx_uv):
        dist = np.hypot(*(uv_det - uv).T) if len(uv_det) else np.zeros(0)
        near = [int(i) for i in np.argsort(dist) if dist[i] < gate]
        if len(near) > 1 and dist[near[1]] < gate:
            missing.append((pid, "two discs inside the guide gate"))
            continue
        if near and near[0] not in used:
            used.add(near[0])
            found.append((pid, detections.accepted[near[0]]))
            continue
        fit = fit_disc(image, uv, shape_from_axes(start_d / 2, start_d / 2, 0.0), valid=valid)
        reason = quality_reason(fit, cfg)
        if not reason and np.hypot(*(fit.centre - uv)) > gate:
            reason = "disc found outside the guide gate"
        if reason:
            missing.append((pid, f"not found: {reason}"))
            continue
        found.append((pid, to_detection(fit)))
    return Guided(found, missing)
