"""How the bundle adjustment's cost grows: time and peak memory against images and points.

Blocks: targets on the walls and ceiling of a 12 x 10 x 4 m hall, stations at random places
looking into the upper hemisphere, the paper's equisolid lens, noise 0.1 px, every visible
target measured (optionally at most `rays` images per target). A free-network bundle: all
points are unknowns, their reference coordinates (truth + 2 cm noise) only start values, the
ten camera parameters estimated, the engine's own start exteriors (inside the timed call), no
data snooping (each round of it is one more solve of the same size).

Each case runs in its own process (`python -m bench.peers.scaling IMAGES POINTS [RAYS]`
prints one JSON line), so that the peak resident set size (getrusage maxrss) belongs to that
case alone; the increase over the maxrss after building the block is the adjustment's.
"""

import json
import resource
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


def hall_block(n_images, n_points, seed=0, rays=None, noise_px=0.1):
    """(Observations, Reference, truth Camera) of a hall block; targets seen in < 2 images
    are dropped, so the block may hold slightly fewer than n_points."""
    rng = np.random.default_rng(seed)
    truth = Camera("equisolid", *SENSOR, parameter_vector(PAPER_PARAMS))
    points, normals = hall_points(rng, n_points)
    positions = rng.uniform([2.0, 2.0, 1.0], HALL_M - [2.0, 2.0, 2.0], (n_images, 3))
    directions = rng.normal(size=(n_images, 3)) * [1.0, 1.0, 0.7]
    directions[:, 2] = np.abs(directions[:, 2])
    exteriors = [look_exterior(p, d, r) for p, d, r in
                 zip(positions, directions, rng.uniform(-180, 180, n_images))]
    uv = np.zeros((n_images, n_points, 2))
    seen = np.zeros((n_images, n_points), bool)
    for i, ext in enumerate(exteriors):  # per image: memory stays O(points)
        delta = points - ext[:3]
        cam = delta @ rotation_matrix(ext[3:])
        uv[i], ok = truth.project_px(cam)
        facing = -(delta * normals).sum(-1) / np.linalg.norm(delta, axis=-1)
        seen[i] = ok & (incidence_angle(cam) < np.pi / 2) & (facing > np.cos(np.radians(80)))
    if rays is not None:  # keep `rays` random images of each point
        keys = np.where(seen, rng.random(seen.shape), np.inf)
        rank = np.argsort(np.argsort(keys, axis=0), axis=0)
        seen &= rank < rays
    seen &= seen.sum(0) >= 2
    img, pt = np.nonzero(seen)
    kept = np.flatnonzero(seen.any(0))
    ids = np.array([f"P{j}" for j in range(n_points)], dtype=object)
    obs = Observations(tuple(f"im{i:03d}" for i in img), tuple(ids[pt]),
                       uv[img, pt] + rng.normal(0.0, noise_px, (len(img), 2)),
                       np.full((len(img), 2), np.nan), {})
    start = points[kept] + rng.normal(0.0, 0.02, (len(kept), 3))
    ref = Reference(tuple(ids[kept]), start, np.full((len(kept), 3), np.nan),
                    ("control",) * len(kept))
    return obs, ref, truth


def maxrss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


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
    before = maxrss_mb()
    start = time.perf_counter()
    result = adjust(obs, ref, camera, settings)
    wall = time.perf_counter() - start
    after = maxrss_mb()
    return {"images": n_images, "points": len(ref.ids), "rays": rays, "observations": len(obs),
            "unknowns": 6 * n_images + 10 + 3 * len(ref.ids), "wall_s": wall,
            "iterations": int(result.iterations), "sigma0_px": float(result.sigma0_px),
            "converged": bool(result.converged), "peak_rss_mb": after,
            "adjust_rss_mb": after - before}


if __name__ == "__main__":
    from bench.peers.single_thread import limit_opencv_threads

    limit_opencv_threads()
    args = [int(a) for a in sys.argv[1:]]
    print(json.dumps(measure(*args)))
