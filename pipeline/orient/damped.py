"""The damped step of the small Levenberg-Marquardt refinements (resection, prediction).

The bundle adjustment has its own solver (pipeline.adjust.solver, a reduced system with
Nielsen's damping); the resection refinements share this one: raise the damping tenfold until
a step does not increase the cost.
"""

import numpy as np

MAX_DAMPING = 1e8


def damped_step(normal, grad, damping_matrix, damping, cost, trial):
    """Solve (N + damping D) dx = g, multiplying damping by 10 until trial(dx) costs no more
    than `cost` (or the damping exceeds MAX_DAMPING; a singular system gives dx = 0).

    trial(dx) -> (new cost, anything the caller keeps). Returns (dx, new cost, kept, damping).
    """
    while True:
        try:
            step = np.linalg.solve(normal + damping * damping_matrix, grad)
        except np.linalg.LinAlgError:
            step = np.zeros(len(normal))
        cost_new, kept = trial(step)
        if cost_new <= cost or damping > MAX_DAMPING:
            return step, cost_new, kept, damping
        damping *= 10.0
