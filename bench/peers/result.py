"""What every calibrator adapter returns, so the metrics treat all of them alike."""

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pipeline.camera import project_object

REPEATS = 5  # timings: median of this many calls while a call takes < 2 s


@dataclass
class Fit:
    """One calibration of one scenario by one method.

    project_rays(rays (N, 3) in the truth camera frame) -> (uv_px (N, 2),
    valid (N,)): the fitted lens alone, no pose. project_held() -> (uv_px, valid) for the
    scenario's held-out observations, with the fit's own poses. valid False means the
    method cannot image that ray or point (a failure, counted as such, never a NaN).
    """

    method: str
    ok: bool
    message: str = ""
    wall_s: float = float("nan")
    rms_px: float = float("nan")          # reprojection RMS per coordinate of the fitted data
    n_used: int = 0                       # observations the fit used
    dropped: dict = field(default_factory=dict)   # observations it could not take, by reason
    extra: dict = field(default_factory=dict)     # method-specific numbers (xi, sigma0, ...)
    project_rays: Callable | None = None
    project_held: Callable | None = None


def failed(method, message, **kwargs):
    return Fit(method, False, message, **kwargs)


def timed(call, repeats=REPEATS, cheap_s=2.0):
    """(result of the last call, median wall time): repeats only while a call is cheap.

    Each call must start from the same inputs (the adapters pass fresh copies)."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
        if times[-1] > cheap_s:
            break
    return result, float(np.median(times))


def paired_ratio(call_a, call_b, rounds=REPEATS):
    """Median over rounds of time(call_b) / time(call_a), the calls alternating so that both
    see the same load: steadier than a ratio of separately measured medians."""
    ratios = []
    for _ in range(rounds):
        _, time_a = timed(call_a, 1)
        _, time_b = timed(call_b, 1)
        ratios.append(time_b / time_a)
    return float(np.median(ratios))


def rms_per_coordinate(residuals_px):
    r = np.asarray(residuals_px, float).reshape(-1)
    return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")


def to_opencv_frame(points_cam):
    """Our camera frame (x right, y up, looking along -z) -> OpenCV (x right, y down, z ahead)."""
    return np.asarray(points_cam, float) * np.array([1.0, -1.0, -1.0])


def camera_projections(scenario, camera, exteriors):
    """project_rays and project_held of a fitted pipeline.camera.Camera with per-image
    exteriors (n_images, 6): the two callables of a Fit of our lens model."""
    def project_rays(rays):
        xy, ok = camera.project_mm(rays)
        return camera.mm_to_px(xy), ok

    def project_held():
        xy, ok = project_object(camera.model, scenario.points[scenario.held_point],
                                exteriors[scenario.held_image], camera.params)
        return camera.mm_to_px(xy), ok
    return project_rays, project_held
