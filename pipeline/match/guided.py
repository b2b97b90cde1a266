"""Guided measurement (config input.approximate): approximate image positions with ids replace
identification. Each listed target is measured near its position and keeps its id.

Per listed target: the disc detection found inside `guide_gate_px` of the position (much
smaller discs beside it, specks, do not count against it); else a local search: the window
around the position is thresholded against its own median level (the ratio test of
detect/candidates.py), and the component nearest the position starts the disc fit, so a
guide that is off by up to the gate is re-centred; else fits started at the position over
a few sizes around the size of the nearby discs (or over the configured size range). A fit
counts only if it passes every quality test and lands inside the gate; a guide position is
never a measurement. Targets not measured keep their reason.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.detect import candidates as cand
from pipeline.detect.detector import measure, to_detection
from pipeline.detect.ellipse import shape_from_axes

NEIGHBOURS = 4           # nearby discs that give the start size
SPECK_FRACTION = 0.5     # a disc under this x the largest inside the gate is a speck beside it
SIZE_STEPS = (1.0, 0.7, 1.4, 0.5, 2.0)  # start sizes tried, x the start diameter


@dataclass
class Guided:
    """Measured (id, Detection) pairs and (id, reason) for listed targets not found."""

    found: list
    missing: list


def local_diameter(uv, uv_det, diam, k=NEIGHBOURS):
    """Median diameter (px) of the `k` accepted discs nearest `uv`, or None if there are none."""
    if not len(uv_det):
        return None
    near = np.argsort(np.hypot(*(uv_det - uv).T))[:k]
    return float(np.median(diam[near]))


def _in_gate(uv, uv_det, diam, gate):
    """Indices of the detections inside the gate that are not specks beside a larger disc."""
    if not len(uv_det):
        return []
    inside = np.flatnonzero(np.hypot(*(uv_det - uv).T) < gate)
    if len(inside) > 1:
        inside = inside[diam[inside] >= SPECK_FRACTION * diam[inside].max()]
    return [int(i) for i in inside]


def _local_candidate(image, uv, start_d, cfg):
    """The thresholded component nearest `uv` in a window around it: (centre, shape) or None."""
    h, w = image.shape
    half = int(np.ceil(cfg.guide_gate_px + 1.5 * start_d))
    u0, v0 = int(round(uv[0])), int(round(uv[1]))
    x0, y0 = max(u0 - half, 0), max(v0 - half, 0)
    x1, y1 = min(u0 + half + 1, w), min(v0 + half + 1, h)
    if x1 - x0 < 5 or y1 - y0 < 5:
        return None
    patch = np.ascontiguousarray(image[y0:y1, x0:x1])
    level = float(np.median(patch))
    ratio = cfg.threshold_ratio
    mask = (patch > ratio * level + 0.01) if cfg.polarity == "bright" else \
        (patch < level / ratio - 0.01)
    min_area = max(int(np.pi / 4 * (cfg.min_diameter_px * 0.6) ** 2), 3)
    comps, _ = cand.components(mask.astype(np.uint8), min_area, mask.size)
    if not comps:
        return None
    offset = np.array([x0, y0], float)
    dist = [np.hypot(*(c.centre + offset - uv)) for c in comps]
    best = comps[int(np.argmin(dist))]
    if min(dist) > cfg.guide_gate_px + 0.5 * start_d:
        return None
    return best.centre + offset, best.shape


def _starts(image, uv, start_d, cfg):
    """Start (centre, shape) pairs for the disc fit of a listed target with nothing found."""
    local = _local_candidate(image, uv, start_d, cfg)
    if local is not None:
        yield local
    for f in SIZE_STEPS:
        d = float(np.clip(f * start_d, cfg.min_diameter_px, cfg.max_diameter_px))
        yield uv, shape_from_axes(d / 2, d / 2, 0.0)


def measure_listed(image, valid, uv, start_d, cfg, lit=None):
    """(DiscFit, '') of the listed target at `uv`, or (None, reason) from the first start."""
    first = ""
    for centre, shape in _starts(image, uv, start_d, cfg):
        fit, reason = measure(image, valid, centre, shape, cfg, lit)
        if not reason and np.hypot(*(fit.centre - uv)) > cfg.guide_gate_px:
            reason = "disc found outside the guide gate"
        if not reason:
            return fit, ""
        first = first or reason
    return None, first


def guide(detections, approx_ids, approx_uv, image, valid, cfg):
    """Measure each listed target (module doc); `image` is the linear green image, `valid`
    its sample mask or None."""
    uv_det = detections.uv_px
    diam = np.array([d.diameter_px for d in detections.accepted])
    approx_uv = np.asarray(approx_uv, float).reshape(-1, 2)
    gate = cfg.guide_gate_px
    default_d = float(np.median(diam)) if len(diam) else np.sqrt(cfg.min_diameter_px
                                                                 * cfg.max_diameter_px)
    found, missing, used = [], [], {}
    for pid, uv in zip(approx_ids, approx_uv):
        near = _in_gate(uv, uv_det, diam, gate)
        if len(near) > 1:
            missing.append((pid, "two discs inside the guide gate"))
            continue
        if near:
            if near[0] in used:
                missing.append((pid, f"its disc is already measured as {used[near[0]]}"))
                continue
            used[near[0]] = pid
            found.append((pid, detections.accepted[near[0]]))
            continue
        start_d = local_diameter(uv, uv_det, diam) or default_d
        fit, reason = measure_listed(image, valid, uv, start_d, cfg, detections.lit)
        if fit is None:
            missing.append((pid, f"not found: {reason}"))
            continue
        taken = [q for q, d in found if np.hypot(*(d.uv_px - fit.centre)) < 0.25 * start_d]
        if taken:
            missing.append((pid, f"its disc is already measured as {taken[0]}"))
            continue
        found.append((pid, to_detection(fit)))
    return Guided(found, missing)
