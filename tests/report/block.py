"""A small synthetic block (tests.blocks) and Results holding its truth, for report tests."""

import numpy as np

from pipeline.camera import PAPER_LENS, PARAM_NAMES, Camera, parameter_vector
from pipeline.results import Estimate
from tests.blocks import make_block as simulate
from tests.results_factory import exterior_estimates, point, results_for

TRUTH = parameter_vector(PAPER_LENS)
STATIONS = {
    "img_00": np.array([0.0, 0.0, 1.3, np.pi, 0.0, 0.0]),
    "img_01": np.array([0.6, -0.4, 1.2, np.pi - 0.3, 0.2, 1.0]),
    "img_02": np.array([-0.7, 0.5, 1.4, np.pi + 0.25, -0.2, -0.5]),
}


def make_block(rng, noise_px=0.1, n_points=120):
    """(Results with the truth as values, observations with noise) of a room block."""
    cam = Camera("equisolid", 1500, 1000, 0.024, TRUTH)
    xyz = np.column_stack([rng.uniform(-2, 2, n_points), rng.uniform(-2.5, 2.5, n_points),
                           np.full(n_points, 3.0)])
    roles = ["check" if i % 10 == 0 else "control" for i in range(n_points)]
    obs = simulate(rng, xyz, np.array(list(STATIONS.values())), TRUTH, cam, noise_px,
                   min_rays=1, names=tuple(STATIONS), ids=[str(i) for i in range(n_points)],
                   max_incidence_deg=180.0).observations
    n = len(obs)
    results = results_for(
        cam, iterations=4, sigma0_px=noise_px, n_observations=2 * n,
        n_unknowns=3 * n_points + 18 + 10, redundancy=2 * n - 3 * n_points - 28,
        interior_common={n: Estimate(float(v), 1e-4 if i < 6 else 0.0)
                         for i, (n, v) in enumerate(zip(PARAM_NAMES, TRUTH))},
        images={name: exterior_estimates(ext, 1e-4, 1e-3) for name, ext in STATIONS.items()},
        points={str(i): point(p, (1e-4, 1e-4, 2e-4), role)
                for i, (p, role) in enumerate(zip(xyz, roles))},
        object_precision_rms_mm={"X": 0.1, "Y": 0.1, "Z": 0.2},
        correlations=({"a": "A1", "b": "A2", "r": -0.93},),
        outliers=({"image": "img_01", "id": obs.ids[n // 2], "normalized_residual": 7.5},),
        check_points={"n": 12, "rms_mm": {"X": 0.1, "Y": 0.1, "Z": 0.2}})
    return results, obs
