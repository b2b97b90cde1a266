"""detect(image, targets_cfg) -> Detections: every disc measured in one image, coded ones with
their marker id, and every rejected candidate with its reason.

Order: candidates (local contrast, components, shape, surround) -> subpixel model fit
(ellipse.py) -> quality tests -> ArUco markers, each claiming the disc at its offset
(coded.py; a disc the candidates missed is fitted at the marker's prediction). Identification
of uncoded discs and the geometric check of marker ids come later (pipeline.match).
"""

from dataclasses import dataclass, field

import numpy as np

from pipeline.detect import candidates as cand
from pipeline.detect import coded
from pipeline.detect.ellipse import fit_disc
from pipeline.detect.imageio import GreenImage, from_array
from pipeline.detect.lit import LitRegion, lit_region
from pipeline.detect.population import too_small


@dataclass(frozen=True)
class Detection:
    """A measured disc: centre (u, v) px, std (su, sv) px, marker id (None if uncoded), quality."""

    uv_px: np.ndarray
    std_px: np.ndarray
    marker_id: int | None
    diameter_px: float
    axis_ratio: float
    contrast: float
    fit_rms: float      # relative to the contrast
    blur_px: float
    shape: np.ndarray = field(repr=False)


@dataclass
class Detections:
    """All discs of one image, rejected candidates with reasons, and the markers read."""

    image_shape: tuple
    accepted: list
    rejected: list
    markers: list
    marker_rejections: list = field(default_factory=list)  # (Marker, reason)
    lit: LitRegion | None = field(default=None, repr=False)

    @property
    def uv_px(self):
        return np.array([d.uv_px for d in self.accepted]).reshape(-1, 2)

    @property
    def std_px(self):
        return np.array([d.std_px for d in self.accepted]).reshape(-1, 2)

    @property
    def marker_ids(self):
        return [d.marker_id for d in self.accepted]

    def summary(self):
        n_coded = sum(d.marker_id is not None for d in self.accepted)
        return {"found": len(self.accepted), "coded": n_coded,
                "uncoded": len(self.accepted) - n_coded, "rejected": len(self.rejected),
                "markers": len(self.markers), "markers_rejected": len(self.marker_rejections)}


def _as_green(image):
    return image if isinstance(image, GreenImage) else from_array(image)


def quality_reason(fit, cfg):
    """Why a fit is not a target ('' if it is one)."""
    if not fit.ok:
        return fit.reason
    axes = fit.axes_px
    contrast = cand.polarity_sign(cfg.polarity) * fit.contrast
    if contrast <= 0:
        return "wrong polarity"
    top = max(abs(fit.inner), abs(fit.outer), 1e-9)
    if contrast / top < cfg.min_contrast:
        return "contrast too low"
    if fit.relative_rms > cfg.max_fit_rms:
        return "disc model does not fit (partly hidden, glare or not a disc)"
    if fit.side_rms > cfg.max_side_rms:
        return "disc model does not fit on one side (partly hidden or clipped, or not a disc)"
    if not cfg.min_diameter_px <= fit.diameter_px <= cfg.max_diameter_px:
        return "size out of range"
    minor, major = axes  # DiscFit.axes_px is (minor, major)
    if minor < cfg.min_axis_ratio * major:
        return "too elongated"
    if fit.blur_px > max(0.5 * minor, 1.5):
        return "edge too blurred for its size"
    return ""


def measure(image, valid, centre, shape, cfg, lit=None):
    """Disc fit started at `centre` with ellipse `shape`, and why it is not a target ('' if
    it is one); `lit` (LitRegion) flags discs that may be clipped by the image circle."""
    fit = fit_disc(image, centre, shape, valid=valid)
    reason = quality_reason(fit, cfg)
    if not reason and lit is not None and lit.clipped(fit.centre, fit.shape):
        reason = "clipped by the image circle (next to the unlit part of the image)"
    if not reason:
        # Again around the fitted ellipse: a fit started from a guide or a marker had no
        # candidate test, and the remainder of a partly hidden disc has the edge beside it.
        reason = surround_reason(image, fit.centre, fit.shape, cand.polarity_sign(cfg.polarity))
    return fit, reason


def to_detection(fit, marker_id=None):
    axes = fit.axes_px
    return Detection(fit.centre, fit.std, marker_id, fit.diameter_px, float(axes[0] / axes[1]),
                     abs(float(fit.contrast)), float(fit.relative_rms), float(fit.blur_px),
                     fit.shape)


def surround_reason(image, centre, shape, sign):
    """Why the ring around an ellipse is not a target's surround ('' if it is one)."""
    levels = cand.surround(image, centre, shape)
    if levels is None:
        return "too close to the image border"
    core, ring, spread = levels
    if sign * (core - ring) <= 0:
        return "not brighter than its surround" if sign > 0 else "not darker than its surround"
    # The surround of a disc is one flat level (the black square, or the paper of a dark
    # dot): its spread must be small against the disc's contrast.
    if spread > 0.5 * sign * (core - ring):
        return "surround not uniform (not a target disc)"
    return ""


def find_discs(image, valid, cfg, marker_mask=None, lit=None):
    """Fitted discs and rejections from candidates of the (linear green) image; candidates on
    `marker_mask` (ArUco markers read) are marker modules, not discs; `lit` (LitRegion)
    skips candidates outside the image circle and flags discs clipped by it."""
    min_area = max(int(np.pi / 4 * (cfg.min_diameter_px * 0.6) ** 2), 3)
    max_area = int(np.pi / 4 * cfg.max_diameter_px ** 2 * 1.3)
    window = 2.5 * cfg.max_diameter_px
    mask = cand.binary(image, window, cfg.threshold_ratio, cfg.polarity)
    sign = cand.polarity_sign(cfg.polarity)
    comps, rejected = cand.components(mask, min_area, max_area, lit=lit)
    fits = []
    for c in comps:
        u, v = np.round(c.centre).astype(int)
        if marker_mask is not None and marker_mask[v, u]:
            rejected.append(cand.Rejected(c.centre, "inside an ArUco marker"))
            continue
        if not 0.75 < c.fill < 1.25:
            rejected.append(cand.Rejected(c.centre, "component not elliptical"))
            continue
        reason = surround_reason(image, c.centre, c.shape, sign)
        if reason:
            rejected.append(cand.Rejected(c.centre, reason))
            continue
        fit, reason = measure(image, valid, c.centre, c.shape, cfg, lit)
        if reason:
            rejected.append(cand.Rejected(fit.centre if fit.ok else c.centre, reason,
                                          fit.diameter_px if fit.ok else np.nan))
            continue
        fits.append(fit)
    return _unique(fits, rejected), rejected


def _unique(fits, rejected):
    """Drop the second of two fits that converged onto the same disc."""
    fits = sorted(fits, key=lambda f: f.relative_rms)
    uv = np.array([f.centre for f in fits]).reshape(-1, 2)
    radius = 0.5 * np.array([f.diameter_px for f in fits])
    keep = np.ones(len(fits), bool)
    for i in range(1, len(fits)):
        near = np.hypot(*(uv[:i] - uv[i]).T) < radius[:i]
        if (near & keep[:i]).any():
            keep[i] = False
            rejected.append(cand.Rejected(uv[i], "duplicate of another disc"))
    return [f for f, k in zip(fits, keep) if k]


def detect(image, cfg, markers=True):
    """Detections of one image (array or GreenImage) under TargetsConfig `cfg`."""
    green = _as_green(image)
    image = green.data
    lit = lit_region(image, 2.5 * cfg.max_diameter_px)
    found_markers = []
    # A dark sheet's markers are ordinary black-on-white ArUco markers, read alike.
    if markers:
        dictionary = coded.get_dictionary(cfg.dictionary)
        found_markers, _ = coded.detect_markers(lit.blank_unlit(green.encoded8()), dictionary,
                                                cfg.min_marker_px, cfg.marker_side,
                                                cfg.marker_offset)
    marker_mask = coded.marker_mask(green.shape, found_markers) if found_markers else None
    fits, rejected = find_discs(image, green.valid, cfg, marker_mask, lit)
    result = Detections(green.shape, [], rejected, [], lit=lit)
    fits = _fit_missing_coded(image, green.valid, fits, found_markers, cfg, rejected, lit)
    uv = np.array([f.centre for f in fits]).reshape(-1, 2)
    diam = np.array([f.diameter_px for f in fits])
    pick, reasons = coded.assign_discs(found_markers, uv, diam)
    ids = [None] * len(fits)
    for m, k, reason in zip(found_markers, pick, reasons):
        if k >= 0:
            ids[k] = m.marker_id
            result.markers.append(m)
        else:
            result.marker_rejections.append((m, reason))
    fits, ids = _drop_too_small(fits, ids, cfg, rejected)
    result.accepted = [to_detection(f, i) for f, i in zip(fits, ids)]
    return result


def _drop_too_small(fits, ids, cfg, rejected):
    """Uncoded discs much smaller than the discs around them (population.py) are rejected."""
    uv = np.array([f.centre for f in fits]).reshape(-1, 2)
    major = np.array([f.axes_px[1] for f in fits])
    small, pred = too_small(uv, major, np.array([i is not None for i in ids], bool),
                            cfg.min_relative_diameter)
    for k in np.flatnonzero(small):
        rejected.append(cand.Rejected(uv[k], "much smaller than the discs around it (major axis "
                                      f"{major[k]:.1f} px against {pred[k]:.1f} px: a speck or "
                                      "print)", fits[k].diameter_px))
    return ([f for f, s in zip(fits, small) if not s], [i for i, s in zip(ids, small) if not s])


def _fit_missing_coded(image, valid, fits, markers, cfg, rejected, lit):
    """A marker whose disc no candidate found: fit the disc at the marker's prediction."""
    uv = np.array([f.centre for f in fits]).reshape(-1, 2)
    added = []
    for m in markers:
        if len(uv) and np.min(np.hypot(*(m.to_local(uv).T))) < 1.0:
            continue
        centre, shape = m.disc_prediction()
        if not np.all(np.isfinite(centre)):
            continue
        fit, reason = measure(image, valid, centre, shape, cfg, lit)
        if reason:
            rejected.append(cand.Rejected(centre, f"disc of marker {m.marker_id}: {reason}"))
            continue
        if any(np.hypot(*(fit.centre - a.centre)) < 0.5 * a.diameter_px for a in added):
            continue
        added.append(fit)
    return fits + added
