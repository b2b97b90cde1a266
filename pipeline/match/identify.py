"""Identification of the discs of one image: verify marker ids, then match uncoded discs.

1. Coded discs (marker id read) whose id is in the reference: a robust resection with the
   nominal camera (RANSAC over P3P, pipeline.orient.resection) rejects ids that do not fit,
   about 1 in 60 markers at small sizes.
2. The nominal camera ignores the lens's distortion (tens of px at the image circle), so the
   resection is refined with c, x0, y0, A1-A3 free (match/resection.py): its prediction of
   every reference point then lies within a fraction of a px of the disc.
3. Each remaining disc takes the id of the nearest corrected projection inside a gate of
   `match_gate` x the residual RMS (floored), refusing pairs where a second point lies inside
   the gate too, or two discs claim the same point. Then resection and correction are redone
   with every identified disc, and the matching repeated.

An image with fewer than `min_coded` verified coded targets is reported, not guessed.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import image_centre_px
from pipeline.match.resection import Predictor, refine
from pipeline.orient.resection import robust_resection

RMS_FLOOR_PX = 0.3
MAX_ROUNDS = 8
GATE_GROWTH = 0.05   # of the half diagonal: excess radius that doubles the gate
GATE_CAP = 0.03      # of the half diagonal: the widest gate


@dataclass
class Identification:
    """ids (per detection, str or None), status per detection, the exterior and fit RMS."""

    ids: list
    status: list
    exterior: np.ndarray | None
    rms_px: float
    ok: bool
    message: str = ""

    def counts(self):
        return {s: self.status.count(s) for s in set(self.status)}


def _frame(camera):
    """Image centre (px) and half diagonal (px), the scale of the gates."""
    centre = image_centre_px(camera.width_px, camera.height_px)
    return centre, 0.5 * np.hypot(camera.width_px, camera.height_px)


def _fail(n, ids, status, message):
    return Identification(ids, status, None, float("inf"), False, message)


def identify(uv_px, marker_ids, reference, camera, cfg, rng=None):
    """Ids of the detections (uv_px (N, 2), marker_ids (N,) int or None) of one image.

    `reference` is a pipeline.io.Reference, `camera` the nominal pipeline.camera.Camera,
    `cfg` the TargetsConfig (match_gate, min_coded).
    """
    uv = np.asarray(uv_px, float).reshape(-1, 2)
    n = len(uv)
    index = reference.index()
    ids = [None] * n
    status = ["unmatched"] * n
    coded = []
    for i, m in enumerate(marker_ids):
        if m is None:
            continue
        if str(m) in index:
            coded.append(i)
        else:
            status[i] = "marker id not in reference"
    coded = np.array(coded, int)
    if len(coded) < cfg.min_coded:
        return _fail(n, ids, status, f"only {len(coded)} coded targets with reference "
                     f"coordinates; identification needs {cfg.min_coded}")
    xyz_coded = reference.xyz_m[[index[str(marker_ids[i])] for i in coded]]
    threshold = 0.01 * np.hypot(camera.width_px, camera.height_px)
    est = robust_resection(uv[coded], xyz_coded, camera, rng=rng, threshold_px=threshold)
    if not est.ok:
        return _fail(n, ids, status, f"resection from coded targets failed: {est.message}")
    if est.inliers.sum() < cfg.min_coded:
        return _fail(n, ids, status, f"only {int(est.inliers.sum())} coded targets agree "
                     f"on one pose; identification needs {cfg.min_coded}")
    good = coded[est.inliers]
    pred = refine(Predictor(camera, est.exterior), uv[good],
                  reference.xyz_m[[index[str(marker_ids[i])] for i in good]])
    centre, half = _frame(camera)
    coverage = float(np.hypot(*(uv[good] - centre).T).max())
    ref_of = np.full(n, -2)
    for _ in range(MAX_ROUNDS):
        uv_ref, visible = pred.project(reference.xyz_m)
        rho = np.hypot(*(uv_ref - centre).T)
        # Beyond the radius the identified points cover, the prediction extrapolates the
        # distortion: widen the gate there (quadratically, capped) so the next ring is found.
        excess = np.clip(rho - coverage, 0.0, None) / (GATE_GROWTH * half)
        gates = np.minimum(cfg.match_gate * max(pred.rms_px, RMS_FLOOR_PX) * (1 + excess**2),
                           GATE_CAP * half)
        previous = ref_of
        ref_of, status = _assign(uv, marker_ids, index, coded, uv_ref, visible, gates)
        matched = np.flatnonzero(ref_of >= 0)
        if np.array_equal(ref_of, previous) or len(matched) < 4:
            break
        pred = refine(pred, uv[matched], reference.xyz_m[ref_of[matched]])
        coverage = max(coverage, float(np.hypot(*(uv[matched] - centre).T).max()))
    pred = _final_check(pred, uv, reference.xyz_m, ref_of, status, cfg)
    ids = [reference.ids[k] if k >= 0 else None for k in ref_of]
    return Identification(ids, status, pred.exterior, pred.rms_px, True, "")


def _final_check(pred, uv, xyz, ref_of, status, cfg):
    """The widened gates only search: every identified disc must also lie within the plain
    gate of the final prediction, else it loses its id (a marker module or a fragment that
    took the place of an undetected disc). Edits ref_of and status in place."""
    for _ in range(2):
        matched = np.flatnonzero(ref_of >= 0)
        uv_ref, _ = pred.project(xyz[ref_of[matched]])
        err = np.hypot(*(uv[matched] - uv_ref).T)
        bad = err > cfg.match_gate * max(pred.rms_px, RMS_FLOOR_PX)
        if not bad.any():
            break
        for i in matched[bad]:
            ref_of[i] = -1
            status[i] = "rejected: off the final prediction"
        keep = matched[~bad]
        pred = refine(pred, uv[keep], xyz[ref_of[keep]])
    return pred


def _assign(uv, marker_ids, index, coded, uv_ref, visible, gates):
    """One round: verify coded ids against the prediction, then gate the rest by nearest
    neighbour; `gates` (per reference point) in px."""
    n = len(uv)
    ref_of = np.full(n, -1)
    status = ["unmatched"] * n
    rejected_id = "marker id rejected: does not fit the resection"
    coded_ref = np.array([index[str(marker_ids[i])] for i in coded], int)
    err = np.hypot(*(uv[coded] - uv_ref[coded_ref]).T)
    for i, k, e in zip(coded, coded_ref, err):
        if visible[k] and e < gates[k]:
            ref_of[i], status[i] = k, "coded"
        else:
            status[i] = rejected_id
    for i, m in enumerate(marker_ids):
        if m is not None and str(m) not in index:
            status[i] = "marker id not in reference"
    taken = set(ref_of[ref_of >= 0].tolist())
    free_refs = np.array([k for k in np.flatnonzero(visible) if k not in taken], int)
    rest = np.array([i for i in range(n) if ref_of[i] < 0], int)
    if not len(free_refs) or not len(rest):
        return ref_of, status
    d = np.hypot(*(uv[rest, None, :] - uv_ref[None, free_refs, :]).transpose(2, 0, 1))
    order = np.argsort(d, axis=1)
    rows = np.arange(len(rest))
    d1 = d[rows, order[:, 0]]
    d2 = d[rows, order[:, 1]] if d.shape[1] > 1 else np.full(len(rest), np.inf)
    best = free_refs[order[:, 0]]
    gate = gates[best]
    inside = d1 < gate
    # Refuse a pair when a second reference point could equally be the disc's.
    claim = inside & (d2 > gate + d1)
    counts = np.bincount(best[claim], minlength=len(uv_ref))
    for j, i in enumerate(rest):
        if claim[j] and counts[best[j]] == 1:
            ref_of[i], status[i] = best[j], "matched"
        elif claim[j]:
            status[i] = "ambiguous: two discs claim one reference point"
        elif inside[j]:
            status[i] = "ambiguous: two reference points inside the gate"
    return ref_of, status
