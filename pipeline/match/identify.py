"""Identification of the discs of one image: verify marker ids, then match uncoded discs.

1. Coded discs (marker id read) whose id is in the reference: a robust resection with the
   nominal camera (RANSAC over P3P, pipeline.adjust.initial) rejects ids that do not fit,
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

from pipeline.adjust.initial import robust_resection
from pipeline.match.resection import Predictor, refine

RMS_FLOOR_PX = 0.3
ITERATIONS = 3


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
    ref_of = np.full(n, -1)
    for _ in range(ITERATIONS):
        uv_ref, visible = pred.project(reference.xyz_m)
        ref_of, status, rms = _assign(uv, marker_ids, index, coded, uv_ref, visible, cfg)
        matched = np.flatnonzero(ref_of >= 0)
        pred = refine(pred, uv[matched], reference.xyz_m[ref_of[matched]])
    ids = [reference.ids[k] if k >= 0 else None for k in ref_of]
    return Identification(ids, status, pred.exterior, rms, True, "")


def _assign(uv, marker_ids, index, coded, uv_ref, visible, cfg):
    """One round: verify coded ids against the projection, then gate the rest."""
    n = len(uv)
    ref_of = np.full(n, -1)
    status = ["unmatched"] * n
    coded_ref = np.array([index[str(marker_ids[i])] for i in coded], int)
    err = np.hypot(*(uv[coded] - uv_ref[coded_ref]).T)
    ok = visible[coded_ref]
    rms = max(float(np.sqrt(np.median(err[ok] ** 2) * 1.0)) if ok.any() else np.inf,
              RMS_FLOOR_PX)
    gate = cfg.match_gate * rms
    for i, k, e, v in zip(coded, coded_ref, err, ok):
        if v and e < gate:
            ref_of[i], status[i] = k, "coded"
        else:
            status[i] = "marker id rejected: does not fit the resection"
    taken = set(ref_of[ref_of >= 0].tolist())
    free_refs = np.array([k for k in np.flatnonzero(visible) if k not in taken], int)
    rest = np.array([i for i in range(n) if ref_of[i] < 0 and
                     status[i] in ("unmatched", "marker id rejected: does not fit the resection")],
                    int)
    if len(free_refs) and len(rest):
        d = np.hypot(*(uv[rest, None, :] - uv_ref[None, free_refs, :]).transpose(2, 0, 1))
        order = np.argsort(d, axis=1)
        d1 = d[np.arange(len(rest)), order[:, 0]]
        d2 = d[np.arange(len(rest)), order[:, 1]] if d.shape[1] > 1 else np.full(len(rest), np.inf)
        best = free_refs[order[:, 0]]
        claim = (d1 < gate) & (d2 > gate + d1)
        counts = np.bincount(best[claim], minlength=len(uv_ref))
        for j, i in enumerate(rest):
            if not claim[j]:
                if d1[j] < gate:
                    status[i] = "ambiguous: two reference points inside the gate"
                continue
            if counts[best[j]] > 1:
                status[i] = "ambiguous: two discs claim one reference point"
                continue
            ref_of[i] = best[j]
            status[i] = "matched"
    return ref_of, status, rms
