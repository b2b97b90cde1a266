"""Identification of uncoded targets without reference coordinates: multi-image matching
along the rays of oriented images.

Once the coded targets have oriented the images and calibrated the camera, an uncoded disc
is a ray in object space. A target is a set of rays from different images that meet in one
point; two rays always nearly meet somewhere along their epipolar lines, so a pair is only a
seed and the point it gives must be found again in at least `min_views` images in all:

1. Seeds: every pair of discs of two images whose rays pass within the gate of each other
   (the reprojection of their closest point within `gate_px` in both images, in front of
   both, with at least `min_parallax_deg` between the rays).
2. Each seed's point is projected into every oriented image: the disc nearest the projection
   within the gate supports it, unless a second disc lies within `ambiguity` x the gate (that
   image cannot tell them apart and is not counted). The supported rays are intersected again
   and every ray re-checked against the new point; a hypothesis whose new point is ambiguous
   in some image (a point between two near targets) is never accepted, but still counts as a
   rival below.
3. Hypotheses with at least `min_views` rays, best first (more rays, then smaller RMS), are
   accepted when none of their discs is taken. A hypothesis that shares a disc with another
   one nearly as good (as many rays, RMS within `ambiguity` x) and is not a part of it is
   ambiguous: both are rejected, so a near-ambiguous target gives no id rather than a wrong one.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.camera import project, unproject
from pipeline.orient.resection import forward_intersection


@dataclass(frozen=True)
class MultiviewMatch:
    """groups: per identified target the detection rows (k,) of its rays (one per image);
    points (T, 3) their intersections; rms_px (T,); n_ambiguous hypotheses rejected."""

    groups: tuple
    points: np.ndarray
    rms_px: np.ndarray
    n_ambiguous: int


@dataclass(frozen=True)
class Oriented:
    """The oriented block: camera (pipeline.camera.Camera: model and sensor), params
    (n_images, 10) of each image, rotation (n, 3, 3), centre (n, 3), in the order of `images`."""

    camera: object
    images: tuple
    rotation: np.ndarray
    centre: np.ndarray
    params: np.ndarray

    def project(self, points):
        """uv (n_images, P, 2) and visibility on the sensor (n_images, P) of points (P, 3)."""
        p_cam = np.einsum("aji,apj->api", self.rotation, points[None] - self.centre[:, None])
        xy, ok = project(self.camera.model, p_cam, self.params[:, None])
        uv = self.camera.mm_to_px(xy)
        return uv, ok & self.camera.on_sensor(uv)

    def rays(self, image_of, uv_px):
        """Unit rays (M, 3) in object space of image points, and a validity mask."""
        cam, ok = unproject(self.camera.model, self.camera.px_to_mm(uv_px),
                            self.params[image_of])
        return np.einsum("nij,nj->ni", self.rotation[image_of], cam), ok


def _closest(o1, d1, o2, d2):
    """Distances s1, s2 along two rays of their closest points, and the midpoints."""
    w = o1 - o2
    b = (d1 * d2).sum(-1)
    den = np.maximum(1.0 - b**2, 1e-12)
    e, f = (d1 * w).sum(-1), (d2 * w).sum(-1)
    s1 = (b * f - e) / den
    s2 = (f - b * e) / den
    return s1, s2, 0.5 * (o1 + s1[..., None] * d1 + o2 + s2[..., None] * d2)


def _seeds(block, image_of, uv, rays, gate_px, min_parallax_deg):
    """Seed points (S, 3) from pairs of rays of two images that meet within the gate."""
    seeds = []
    cos_min = np.cos(np.radians(min_parallax_deg))
    for a in range(len(block.images)):
        ia = np.flatnonzero(image_of == a)
        for b in range(a + 1, len(block.images)):
            ib = np.flatnonzero(image_of == b)
            if not len(ia) or not len(ib):
                continue
            d1, d2 = rays[ia][:, None], rays[ib][None]
            s1, s2, mid = _closest(block.centre[a], d1, block.centre[b], d2)
            near = (s1 > 0) & (s2 > 0) & ((d1 * d2).sum(-1) < cos_min)
            if not near.any():
                continue
            i, j = np.nonzero(near)
            points = mid[i, j]
            proj, ok = block.project(points)
            err_a = np.linalg.norm(proj[a] - uv[ia[i]], axis=-1)
            err_b = np.linalg.norm(proj[b] - uv[ib[j]], axis=-1)
            good = ok[a] & ok[b] & (err_a < gate_px) & (err_b < gate_px)
            seeds.append(points[good])
    return np.concatenate(seeds) if seeds else np.zeros((0, 3))


def _support(block, points, trees, rows_of, gate_px, ambiguity):
    """(S, n_images) detection row supporting each point in each image, -1 for none or
    ambiguous, and the count of ambiguous (point, image) cases."""
    proj, ok = block.project(points)
    rows = np.full(ok.shape[::-1], -1)
    ambiguous = np.zeros(ok.shape[::-1], bool)
    for a, tree in enumerate(trees):
        if tree is None:
            continue
        dist, k = tree.query(proj[a], k=2, distance_upper_bound=ambiguity * gate_px)
        dist, k = dist.reshape(-1, 2), k.reshape(-1, 2)
        hit = ok[a] & (dist[:, 0] < gate_px)
        ambiguous[:, a] = hit & np.isfinite(dist[:, 1])
        use = hit & ~ambiguous[:, a]
        rows[use, a] = rows_of[a][k[use, 0]]
    return rows, ambiguous


def _hypotheses(block, seeds, support, uv, rays, image_of, gate_px, min_views):
    """Unique hypotheses (sorted rows, point, rms, clean) grown from the seeds: the rays that
    support a seed, intersected again and re-checked against the new point. `clean`: at that
    point the hypothesis is ambiguous in no image (no second disc near its projection)."""
    rows, _ = support(seeds)
    seed, image = np.nonzero(rows >= 0)
    det = rows[seed, image]
    keep = np.bincount(seed, minlength=len(rows))[seed] >= min_views
    seed, det = seed[keep], det[keep]
    if not len(det):
        return []
    points, ok = forward_intersection(rays[det], block.centre[image_of[det]], seed, len(rows))
    proj, visible = block.project(points)
    err = np.linalg.norm(proj[image_of[det], seed] - uv[det], axis=-1)
    good = ok[seed] & visible[image_of[det], seed] & (err < gate_px)
    _, ambiguous = support(points)
    out = {}
    for s in np.unique(seed[good]):
        mine = good & (seed == s)
        if mine.sum() >= min_views:
            key = tuple(sorted(det[mine]))
            rms = float(np.sqrt(np.mean(err[mine] ** 2)))
            if key not in out or rms < out[key][1]:
                out[key] = (points[s], rms, not ambiguous[s].any())
    return [(key, *value) for key, value in out.items()]


def _select(hypotheses, ambiguity):
    """Greedy acceptance with the ambiguity rule of the module docstring."""
    order = sorted(hypotheses, key=lambda h: (-len(h[0]), h[2]))
    claims = {}
    for k, (key, _, _, _) in enumerate(order):
        for row in key:
            claims.setdefault(row, []).append(k)
    taken, rejected, accepted, n_ambiguous = set(), set(), [], 0
    for k, (key, point, rms, clean) in enumerate(order):
        if k in rejected or taken.intersection(key):
            continue
        if not clean:  # stays a rival of the others, is never accepted itself
            n_ambiguous += 1
            continue
        rivals = {r for row in key for r in claims[row]} - {k}  # rejected ones still count
        close = [r for r in rivals if not set(order[r][0]) <= set(key)
                 and len(order[r][0]) >= len(key) and order[r][2] < ambiguity * rms]
        if close:
            n_ambiguous += 1
            rejected.update(close)
            continue
        accepted.append((np.array(key), point, rms))
        taken.update(key)
    return accepted, n_ambiguous


def match_multiview(block, image_of, uv_px, gate_px, min_views=3, ambiguity=2.0,
                    min_parallax_deg=2.0):
    """MultiviewMatch of unidentified detections: image_of (M,) index into block.images,
    uv_px (M, 2); block an Oriented. No detection is in two groups, no group has two rays of
    one image."""
    image_of = np.asarray(image_of, int)
    uv = np.asarray(uv_px, float).reshape(-1, 2)
    rays, usable = block.rays(image_of, uv)
    rows_of = [np.flatnonzero(usable & (image_of == a)) for a in range(len(block.images))]
    trees = [cKDTree(uv[r]) if len(r) else None for r in rows_of]
    seeds = _seeds(block, np.where(usable, image_of, -1), uv, rays, gate_px, min_parallax_deg)
    empty = MultiviewMatch((), np.zeros((0, 3)), np.zeros(0), 0)
    if not len(seeds):
        return empty
    def support(points):
        return _support(block, points, trees, rows_of, gate_px, ambiguity)

    hypotheses = _hypotheses(block, seeds, support, uv, rays, image_of, gate_px, min_views)
    accepted, n_ambiguous = _select(hypotheses, ambiguity)
    if not accepted:
        return MultiviewMatch((), np.zeros((0, 3)), np.zeros(0), n_ambiguous)
    return MultiviewMatch(tuple(a[0] for a in accepted), np.array([a[1] for a in accepted]),
                          np.array([a[2] for a in accepted]), n_ambiguous)
