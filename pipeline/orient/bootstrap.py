"""Start values of a block from its image measurements alone (no reference coordinates).

1. Pair: among the image pairs sharing the most targets, the relative orientation
   (pipeline.orient.relative, on unit rays of the nominal camera) whose inliers times their
   median parallax is largest: many common targets and a wide baseline.
2. Principal distance: the nominal c may be 20 % off, which bends the rays by degrees at
   90 deg incidence and the relative orientation with them. c is chosen where the pair's
   epipolar errors are smallest (a scan over 0.6-1.6 x nominal, then a bounded 1-D
   minimisation); everything after uses rays and projections with that c.
3. The pair fixes the frame: image 1 at the origin with R = I, image 2 at the unit baseline.
   Common targets are intersected; then image by image (most known targets first) a robust
   resection (P3P + RANSAC) and a new intersection of every target with two oriented rays.

The result is in an arbitrary unit (the first baseline is 1); the free-network bundle
(inner constraints on these start values) refines it and distances give it a scale.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from pipeline.camera import Camera, angles_from_matrix, parameter_vector
from pipeline.errors import InputError
from pipeline.io import Reference
from pipeline.orient.geometry import skew
from pipeline.orient.relative import angular_errors, relative_orientation, triangulation_angles
from pipeline.orient.resection import forward_intersection, robust_resection

MIN_COMMON = 12          # targets two images must share for a relative orientation
CANDIDATE_PAIRS = 8      # pairs with the most common targets that are tried
EPIPOLAR_GATE_DEG = 3.0  # unmodelled distortion of the nominal camera reaches ~3 deg at the rim
PARALLAX_CAP_DEG = 15.0  # beyond this a wider baseline adds nothing to the pair's score
RESECTION_GATE = 0.02    # RANSAC gate of the resections, of the sensor diagonal
MIN_RESECTION = 6        # known targets an image needs to be added
C_RANGE = (0.6, 1.6)     # principal distances scanned, times the nominal one


@dataclass(frozen=True)
class Bootstrap:
    """Start values: reference (targets, role tie, arbitrary unit), exteriors {image: (6,)}
    (X0, Y0, Z0, omega, phi, kappa in rad), the principal distance c_mm used, the pair that
    fixed the frame, images left out and observations (image, id) rejected as gross errors."""

    reference: Reference
    exteriors: dict
    c_mm: float
    pair: tuple
    left_out: tuple
    rejected: tuple


class _Block:
    """Observation index arrays of the block."""

    def __init__(self, observations, camera_cfg):
        self.obs = observations
        self.cfg = camera_cfg
        self.images = observations.image_names()
        self.ids = tuple(dict.fromkeys(observations.ids))
        img = {n: a for a, n in enumerate(self.images)}
        pid = {p: i for i, p in enumerate(self.ids)}
        self.obs_image = np.array([img[n] for n in observations.images], int)
        self.obs_point = np.array([pid[p] for p in observations.ids], int)
        self.table = np.full((len(self.images), len(self.ids)), -1, int)
        self.table[self.obs_image, self.obs_point] = np.arange(len(observations))

    def camera(self, c_mm):
        cfg = self.cfg
        return Camera(cfg.model, cfg.width_px, cfg.height_px, cfg.pixel_size_mm,
                      parameter_vector(c=c_mm))

    def rays(self, c_mm):
        return self.camera(c_mm).unproject_px(self.obs.uv_px)

    def common(self, a, b):
        """Rows (k,) in image a and image b of their common targets."""
        both = (self.table[a] >= 0) & (self.table[b] >= 0)
        return self.table[a, both], self.table[b, both]


def _pair_rays(block, rays, valid, a, b):
    ra, rb = block.common(a, b)
    keep = valid[ra] & valid[rb]
    return ra[keep], rb[keep], rays[ra[keep]], rays[rb[keep]]


def _choose_pair(block, rays, valid, rng):
    present = (block.table >= 0).astype(float)
    counts = present @ present.T
    np.fill_diagonal(counts, 0)
    a_idx, b_idx = np.triu_indices(len(block.images), 1)
    order = np.argsort(-counts[a_idx, b_idx], kind="stable")[:CANDIDATE_PAIRS]
    best, best_score = None, 0.0
    for k in order:
        a, b = int(a_idx[k]), int(b_idx[k])
        if counts[a, b] < MIN_COMMON:
            break
        ra, rb, d1, d2 = _pair_rays(block, rays, valid, a, b)
        rel = relative_orientation(d1, d2, np.radians(EPIPOLAR_GATE_DEG), rng=rng)
        if not rel.ok:
            continue
        parallax = np.degrees(np.median(triangulation_angles(
            rel.rotation, rel.baseline, d1[rel.inliers], d2[rel.inliers])))
        score = rel.inliers.sum() * min(parallax, PARALLAX_CAP_DEG)
        if score > best_score:
            best, best_score = (a, b, ra[rel.inliers], rb[rel.inliers]), score
    if best is None:
        most = int(counts.max()) if counts.size else 0
        raise InputError(f"no two images share {MIN_COMMON} targets that fit one relative "
                         f"orientation (most shared: {most}); without input.reference the "
                         "block is bootstrapped from images that see common coded targets")
    return best


def _epipolar_cost(block, rows_a, rows_b, c_mm, rng):
    """Robust mean squared epipolar error (rad^2) of the pair's inliers with rays at c_mm;
    a ray the model cannot form at this c counts as a full gate."""
    rays, valid = block.rays(c_mm)
    ok = valid[rows_a] & valid[rows_b]
    gate = np.radians(EPIPOLAR_GATE_DEG)
    if ok.sum() < MIN_COMMON:
        return gate**2
    rel = relative_orientation(rays[rows_a[ok]], rays[rows_b[ok]], gate, rng=rng,
                               max_trials=256)
    if not rel.ok:
        return gate**2
    err = angular_errors(skew(rel.baseline) @ rel.rotation, rays[rows_a[ok]], rays[rows_b[ok]])
    total = (np.minimum(err, gate) ** 2).sum() + gate**2 * (~ok).sum()
    return total / len(rows_a)


def _principal_distance(block, rows_a, rows_b, rng):
    nominal = block.cfg.c_mm
    factors = np.exp(np.linspace(np.log(C_RANGE[0]), np.log(C_RANGE[1]), 21))
    costs = [_epipolar_cost(block, rows_a, rows_b, nominal * f, rng) for f in factors]
    k = int(np.argmin(costs))
    lo, hi = np.log(factors[max(k - 1, 0)]), np.log(factors[min(k + 1, len(factors) - 1)])
    fit = minimize_scalar(lambda x: _epipolar_cost(block, rows_a, rows_b, nominal * np.exp(x),
                                                   rng),
                          bounds=(lo, hi), method="bounded", options={"xatol": 1e-3})
    return float(nominal * np.exp(fit.x))


def _intersect(block, rays, usable, rotation, centre, oriented):
    """Every target with two usable rays from oriented images: points (P, 3), ok (P,)."""
    rows = np.flatnonzero(usable & oriented[block.obs_image])
    a = block.obs_image[rows]
    rays_obj = np.einsum("nij,nj->ni", rotation[a], rays[rows])
    return forward_intersection(rays_obj, centre[a], block.obs_point[rows], len(block.ids))


def bootstrap(observations, camera_cfg, rng=None):
    """Bootstrap of io.Observations with config.CameraConfig `camera_cfg` (nominal camera).

    Raises InputError when no pair of images can be relatively oriented.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    block = _Block(observations, camera_cfg)
    if len(block.images) < 2:
        raise InputError(f"{len(block.images)} image(s) with targets; calibration without "
                         "input.reference needs at least two images sharing targets")
    rays, valid = block.rays(camera_cfg.c_mm)
    a, b, rows_a, rows_b = _choose_pair(block, rays, valid, rng)
    c_mm = _principal_distance(block, rows_a, rows_b, rng)
    rays, valid = block.rays(c_mm)
    ra, rb, d1, d2 = _pair_rays(block, rays, valid, a, b)
    rel = relative_orientation(d1, d2, np.radians(EPIPOLAR_GATE_DEG), rng=rng)
    if not rel.ok:
        raise InputError(f"images {block.images[a]} and {block.images[b]}: no relative "
                         f"orientation with c = {c_mm:.3f} mm ({rel.message})")
    n_img = len(block.images)
    rotation = np.tile(np.eye(3), (n_img, 1, 1))
    centre = np.zeros((n_img, 3))
    rotation[b], centre[b] = rel.rotation, rel.baseline
    oriented = np.zeros(n_img, bool)
    oriented[[a, b]] = True
    usable = valid.copy()
    pair_rows = block.table[[a, b]].ravel()
    usable[pair_rows[pair_rows >= 0]] = False
    usable[np.concatenate([ra[rel.inliers], rb[rel.inliers]])] = True
    points, known = _intersect(block, rays, usable, rotation, centre, oriented)
    camera = block.camera(c_mm)
    gate = RESECTION_GATE * np.hypot(camera_cfg.width_px, camera_cfg.height_px)
    # An image whose resection failed is tried again only once it sees more known targets.
    failed_at = np.full(n_img, -1)
    while True:
        counts = ((block.table >= 0) & known[None]).sum(1)
        counts = np.where(oriented | (counts <= failed_at), -1, counts)
        k = int(np.argmax(counts))
        if counts[k] < MIN_RESECTION:
            break
        rows = block.table[k, known & (block.table[k] >= 0)]
        est = robust_resection(observations.uv_px[rows], points[block.obs_point[rows]], camera,
                               rng=rng, threshold_px=gate)
        if not est.ok:
            failed_at[k] = counts[k]
            continue
        oriented[k] = True
        rotation[k], centre[k] = est.rotation, est.exterior[:3]
        usable[rows[~est.inliers]] = False
        points, known = _intersect(block, rays, usable, rotation, centre, oriented)
    ids = tuple(block.ids[p] for p in np.flatnonzero(known))
    reference = Reference(ids, points[known], np.full((len(ids), 3), np.nan),
                          ("tie",) * len(ids))
    exteriors = {block.images[k]: np.concatenate([centre[k], angles_from_matrix(rotation[k])])
                 for k in np.flatnonzero(oriented)}
    rejected = tuple((observations.images[i], observations.ids[i])
                     for i in np.flatnonzero(valid & ~usable & oriented[block.obs_image]))
    left_out = tuple(block.images[k] for k in np.flatnonzero(~oriented))
    return Bootstrap(reference, exteriors, c_mm, (block.images[a], block.images[b]), left_out,
                     rejected)
