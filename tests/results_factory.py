"""Results (pipeline.results) of a known camera and block, built through the codec's types.

For tests of the stages that read results (report, exports, rectify) without running an
adjustment: the fields a test does not care about get neutral values.
"""

from pipeline.camera import EXTERIOR_NAMES, rad_to_gon
from pipeline.results import Estimate, ObjectPoint, Results, Sensor

DEFAULTS = dict(mode="bundle", interior_mode="common", converged=True, iterations=1,
                sigma0_px=1.0, n_observations=0, n_unknowns=0, redundancy=0, images={},
                interior_per_image={}, points={},
                object_precision_rms_mm={"X": 0.0, "Y": 0.0, "Z": 0.0}, correlations=(),
                outliers=(), parameters_estimated=(), datum="free",
                residuals={"rms_px": 0.0, "max_px": 0.0}, n_image_points=0,
                max_incidence_deg=None, sigma_px_apriori=1.0, variance_factor=1.0,
                warnings=())


def estimates(entries, std=0.0):
    """{name: Estimate} from {name: value or {"value"[, "std"]}}."""
    return {name: Estimate(float(e["value"]), float(e.get("std", std)))
            if isinstance(e, dict) else Estimate(float(e), std) for name, e in entries.items()}


def exterior_estimates(ext, std_m=0.0, std_gon=0.0):
    """{X0 ... kappa: Estimate} of a (6,) exterior in metres and radians."""
    values = [*ext[:3], *rad_to_gon(ext[3:])]
    stds = [std_m] * 3 + [std_gon] * 3
    return {n: Estimate(float(v), s) for n, v, s in zip(EXTERIOR_NAMES, values, stds)}


def point(xyz, std=(0.0, 0.0, 0.0), role="tie"):
    return ObjectPoint(tuple(Estimate(float(v), float(s)) for v, s in zip(xyz, std)), role)


def results_for(camera, std=0.0, **fields):
    """Results holding `camera` as its common interior (each parameter with `std`)."""
    sensor = Sensor(camera.model, camera.width_px, camera.height_px, camera.pixel_size_mm)
    common = {n: Estimate(float(v), std) for n, v in camera.parameter_dict().items()}
    return Results(**{**DEFAULTS, "model": camera.model, "camera": sensor,
                      "interior_common": common, **fields})
