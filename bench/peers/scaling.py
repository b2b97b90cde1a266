"""How the bundle adjustment's cost grows: time and peak memory against images and points.

Blocks: targets on the walls and ceiling of a 12 x 10 x 4 m hall, stations at random places
looking into the upper hemisphere, the paper's equisolid lens, noise 0.1 px, every visible
target measured (optionally at most `rays` images per target). A free-network bundle: all
points are unknowns, their reference coordinates (truth + 2 cm noise) only start values, the
ten camera parameters estimated, the engine's own start exteriors (inside the timed call), no
data snooping (each round of it is one more solve of the same size).

Each case runs in a freshly started process (`python -m bench.peers.scaling IMAGES POINTS
[RAYS]` prints one JSON line). The peak resident set size is read from /proc (VmHWM of the
process's own address space); it is reset after the block is built, so the adjustment's peak
and its increase over the resident size before it are its own.
"""

import json
import sys
import time

import numpy as np

from bench.peers.scenario import NOMINAL_C_MM, PAPER_PARAMS, SENSOR, look_exterior
from pipeline.camera import Camera, incidence_angle, parameter_vector, rotation_matrix
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.io import Observations, Reference

HALL_M = np.array([12.0, 10.0, 4.0])
FACES = ((2, 1, -1.0), (0, 0, 1.0), (0, 1, -1.0), (1, 0, 1.0), (1, 1, -1.0))  # axis, side, n


def hall_points(rng, n):
    """n points on the ceiling and walls, area-weighted; their inward normals."""
    areas = np.array([HALL_M[[a for a in range(3) if a != axis]].prod() for axis, _, _ in FACES])
    face = rng.choice(len(FACES), size=n, p=areas / areas.sum())
    xyz = rng.uniform(0.05, 0.95, (n, 3)) * HALL_M
    normals = np.zeros((n, 3))
    for k, (axis, side, sign) in enumerate(FACES):
        on = face == k
        xyz[on, axis] = side * HALL_M[axis]
        normals[on, axis] = sign
    return xyz, normals


def _observe(truth, rotations, exteriors, points, normals, img, pt):
    """uv (M, 2) of candidate pairs (image img[k], point pt[k]) and whether it is measured:
    imaged on the sensor, within 90 degrees of the axis, not at a grazing angle."""
    delta = points[pt] - exteriors[img, :3]
    cam = (delta[:, None, :] @ rotations[img])[:, 0]  # x^T = (X - X0)^T R
    uv, ok = truth.project_px(cam)
    facing = -(delta * normals[pt]).sum(-1) / np.linalg.norm(delta, axis=-1)
    return uv, ok & (incidence_angle(cam) < np.pi / 2) & (facing > np.cos(np.radians(80)))


def _all_pairs(n_images, n_points):
    for i in range(n_images):  # per image: memory stays O(points)
        yield np.full(n_points, i), np.arange(n_points)


def _capped_pairs(rng, n_images, n_points, rays, observe):
    """(image, point) of `rays` random images among those that measure each point: 4 x rays
    candidate images per point are drawn and checked, so memory stays O(points x rays)
    however many images there are (a dense images x points table of a 1000-image block would
    be 1.6 GB)."""
    cand = np.sort(rng.integers(0, n_images, (n_points, 4 * rays)), axis=1)
    valid = np.ones(cand.shape, bool)
    valid[:, 1:] = cand[:, 1:] != cand[:, :-1]  # drawn twice: once
    pt = np.broadcast_to(np.arange(n_points)[:, None], cand.shape)
    seen = observe(cand.ravel(), pt.ravel()).reshape(cand.shape) & valid
    keys = np.where(seen, rng.random(cand.shape), np.inf)
    pick = np.argsort(keys, axis=1)[:, :rays]
    keep = np.take_along_axis(seen, pick, 1)
    return np.take_along_axis(cand, pick, 1)[keep], np.take_along_axis(pt, pick, 1)[keep]


def hall_block(n_images, n_points, seed=0, rays=None, noise_px=0.1):
    """(Observations, Reference, truth Camera) of a hall block; targets seen in < 2 images
    are dropped, so the block may hold slightly fewer than n_points. With `rays`, each
    target is measured in at most that many images, chosen at random."""
    rng = np.random.default_rng(seed)
    truth = Camera("equisolid", *SENSOR, parameter_vector(PAPER_PARAMS))
    points, normals = hall_points(rng, n_points)
    positions = rng.uniform([2.0, 2.0, 1.0], HALL_M - [2.0, 2.0, 2.0], (n_images, 3))
    directions = rng.normal(size=(n_images, 3)) * [1.0, 1.0, 0.7]
    directions[:, 2] = np.abs(directions[:, 2])
    exteriors = np.array([look_exterior(p, d, r) for p, d, r in
                          zip(positions, directions, rng.uniform(-180, 180, n_images))])
    rotations = rotation_matrix(exteriors[:, 3:])

    def observe(img, pt):
        return _observe(truth, rotations, exteriors, points, normals, img, pt)[1]

    if rays is None:
        pairs = [(i[m], p[m]) for i, p in _all_pairs(n_images, n_points)
                 for m in [observe(i, p)]]
        img, pt = (np.concatenate(x) for x in zip(*pairs))
    else:
        img, pt = _capped_pairs(rng, n_images, n_points, rays, observe)
    counts = np.bincount(pt, minlength=n_points)
    keep = counts[pt] >= 2
    img, pt = img[keep], pt[keep]
    order = np.lexsort((pt, img))
    img, pt = img[order], pt[order]
    uv = _observe(truth, rotations, exteriors, points, normals, img, pt)[0]
    kept = np.flatnonzero(counts >= 2)
    ids = np.array([f"P{j}" for j in range(n_points)], dtype=object)
    names = np.array([f"im{i:04d}" for i in range(n_images)], dtype=object)
    obs = Observations(tuple(names[img]), tuple(ids[pt]),
                       uv + rng.normal(0.0, noise_px, (len(img), 2)),
                       np.full((len(img), 2), np.nan), {})
    start = points[kept] + rng.normal(0.0, 0.02, (len(kept), 3))
    ref = Reference(tuple(ids[kept]), start, np.full((len(kept), 3), np.nan),
                    ("control",) * len(kept))
    return obs, ref, truth


def _status_mb(field):
    """VmHWM / VmRSS of this process in MB from /proc: the peak belongs to this process's own
    address space, unlike getrusage's maxrss, which after fork + exec carries the parent's
    peak (a child of a 313 MB parent reported 313 MB)."""
    with open("/proc/self/status", encoding="ascii") as handle:
        for line in handle:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0  # kB
    raise RuntimeError(f"no {field} in /proc/self/status")


def _reset_peak():
    """Restart VmHWM at the current RSS (Linux >= 4.0), so the peak is the adjustment's."""
    with open("/proc/self/clear_refs", "w", encoding="ascii") as handle:
        handle.write("5")


def measure(n_images, n_points, rays=None, seed=0):
    """One case, in this process: sizes, wall time and memory of one adjust() call."""
    from pipeline.adjust import adjust

    obs, ref, truth = hall_block(n_images, n_points, seed, rays)
    camera = CameraConfig(width_px=truth.width_px, height_px=truth.height_px,
                          pixel_size_mm=truth.pixel_size_mm, model=truth.model,
                          c_mm=NOMINAL_C_MM)
    # One adjustment: data snooping would add a re-solve per round of removals.
    settings = AdjustmentConfig(mode="bundle", datum="free", sigma_px=0.1,
                                outlier_rejection=False)
    block_mb = _status_mb("VmHWM")
    _reset_peak()
    before = _status_mb("VmRSS")
    start, cpu = time.perf_counter(), time.process_time()
    result = adjust(obs, ref, camera, settings)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    after = _status_mb("VmHWM")
    n = result.layout.n_images
    return {"images": n_images, "points": len(ref.ids), "rays": rays, "observations": len(obs),
            "unknowns": 6 * n_images + 10 + 3 * len(ref.ids), "wall_s": wall,
            "iterations": int(result.iterations), "sigma0_px": float(result.sigma0_px),
            "converged": bool(result.converged), "peak_rss_mb": max(after, block_mb),
            "adjust_peak_mb": after, "adjust_rss_mb": after - before,
            "cpu_s": cpu, "pair_fill": result.layout.plan.n_pairs / (n * (n + 1) / 2)}


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    print(json.dumps(measure(*args)))
