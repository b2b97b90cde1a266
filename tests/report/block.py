"""A small synthetic block and Results holding its truth, for report tests."""

import numpy as np

from pipeline.camera import PAPER_LENS, PARAM_NAMES, Camera, object_to_camera, parameter_vector
from pipeline.io import Observations
from pipeline.results import Estimate
from tests.results_factory import exterior_estimates, point, results_for

TRUTH = parameter_vector(PAPER_LENS)


def _observe(rng, cam, xyz, stations, noise_px):
    images, ids, uv = [], [], []
    for name, ext in stations.items():
        q, valid = cam.project_px(object_to_camera(xyz, ext))
        for i in np.flatnonzero(valid):
            images.append(name)
            ids.append(str(i))
            uv.append(q[i] + rng.normal(0, noise_px, 2))
    return Observations(tuple(images), tuple(ids), np.array(uv), np.full((len(ids), 2), np.nan),
                        {})


def make_block(rng, noise_px=0.1, n_points=120):
    """(Results with the truth as values, observations with noise) of a room block."""
    cam = Camera("equisolid", 1500, 1000, 0.024, TRUTH)
    xyz = np.column_stack([rng.uniform(-2, 2, n_points), rng.uniform(-2.5, 2.5, n_points),
                           np.full(n_points, 3.0)])
    stations = {
        "img_00": np.array([0.0, 0.0, 1.3, np.pi, 0.0, 0.0]),
        "img_01": np.array([0.6, -0.4, 1.2, np.pi - 0.3, 0.2, 1.0]),
        "img_02": np.array([-0.7, 0.5, 1.4, np.pi + 0.25, -0.2, -0.5]),
    }
    obs = _observe(rng, cam, xyz, stations, noise_px)
    n = len(obs)
    results = results_for(
        cam, iterations=4, sigma0_px=noise_px, n_observations=2 * n,
        n_unknowns=3 * n_points + 18 + 10, redundancy=2 * n - 3 * n_points - 28,
        interior_common={n: Estimate(float(v), 1e-4 if i < 6 else 0.0)
                         for i, (n, v) in enumerate(zip(PARAM_NAMES, TRUTH))},
        images={name: exterior_estimates(ext, 1e-4, 1e-3) for name, ext in stations.items()},
        points={str(i): point(p, (1e-4, 1e-4, 2e-4), "check" if i % 10 == 0 else "control")
                for i, p in enumerate(xyz)},
        object_precision_rms_mm={"X": 0.1, "Y": 0.1, "Z": 0.2},
        correlations=({"a": "A1", "b": "A2", "r": -0.93},),
        outliers=({"image": "img_01", "id": obs.ids[n // 2], "normalized_residual": 7.5},),
        check_points={"n": 12, "rms_mm": {"X": 0.1, "Y": 0.1, "Z": 0.2}})
    return results, obs
