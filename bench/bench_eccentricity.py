"""Eccentricity correction on rendered blocks with d = 20, 40 and 60 mm (docs/adjustment.md).

`python -m bench eccentricity` prints this section. Blocks: bench/eccentricity_blocks.py
(full-size sensor, 4 of the 10 stations). Each block is detected and identified as
`fisheye run` does, bundle-adjusted, then corrected (pipeline.adjust.eccentricity) and
adjusted again. Against the truth:
- bias: the true eccentricity (truth camera and orientation, the scene's own normals) before,
  and what remains of it after the correction computed from the adjusted geometry with the
  estimated normals;
- measured centres: detector centre (corrected) minus the exact projection of the disc centre
  (truth/observations.csv); this includes the detector's noise.
"""

import dataclasses
import time

import numpy as np

from bench.eccentricity_blocks import DIAMETERS_M, IMAGES, LAYOUT, block
from pipeline import config, io
from pipeline.adjust import adjust
from pipeline.adjust.eccentricity import adjust_with_eccentricity, eccentricity_offsets
from pipeline.adjust.target_planes import TargetNormals, facing_cameras
from pipeline.camera import Camera, gon_to_rad
from pipeline.camera.eccentricity import eccentricity_object_mm, mm_to_px_offset
from pipeline.workflow.measure import detect_to_folder


def _rms(v):
    return float(np.sqrt(np.mean(np.sum(np.square(v), axis=-1)))) if len(v) else float("nan")


def _max(v):
    return float(np.hypot(*np.asarray(v).T).max()) if len(v) else float("nan")


def true_eccentricity_px(folder, observations, diameter_m):
    """(n, 2) px eccentricity of each observation through the truth camera, orientation and
    the scene's target normals (truth/targets.csv): what the detector measures in addition."""
    truth = io.read_json(folder / "truth" / "camera.json")
    camera = Camera.from_parameters(truth["model"], truth["width_px"], truth["height_px"],
                                    truth["pixel_size_mm"], truth["parameters"])
    with open(folder / "truth" / "targets.csv", encoding="utf-8") as handle:
        rows = [line.strip().split(",") for line in handle.readlines()[1:]]
    normals = {r[0]: np.array(r[4:7], float) for r in rows}
    ref = io.read_reference(folder / "reference.csv")
    index = ref.index()
    exterior = np.array([[*(truth["images"][i][k] for k in ("X0", "Y0", "Z0")),
                          *gon_to_rad([truth["images"][i][k] for k in ("omega", "phi", "kappa")])]
                         for i in observations.images])
    centres = ref.xyz_m[[index[p] for p in observations.ids]]
    offset, _ = eccentricity_object_mm(camera.model, centres,
                                       np.array([normals[p] for p in observations.ids]),
                                       diameter_m / 2, exterior, camera.params)
    return mm_to_px_offset(offset, camera.pixel_size_mm)


def measure(folder):
    """Detected observations of a block (cached in folder/detect)."""
    cfg = dataclasses.replace(config.load(folder / "config.yaml"), jobs=1)
    if not (folder / "detect" / "observations.csv").is_file():
        detect_to_folder(cfg, folder / "detect", progress=False)
    return cfg, io.read_observations(folder / "detect" / "observations.csv")


def evaluate(diameter_m):
    folder = block(diameter_m)
    cfg, obs = measure(folder)
    ref = io.read_reference(folder / "reference.csv")
    truth = io.read_observations(folder / "truth" / "observations.csv")
    key = {pair: k for k, pair in enumerate(zip(truth.images, truth.ids))}
    error = obs.uv_px - truth.uv_px[[key[pair] for pair in zip(obs.images, obs.ids)]]
    bias = true_eccentricity_px(folder, obs, diameter_m)
    first = adjust(obs, ref, cfg.camera, cfg.adjustment)
    result, corr = adjust_with_eccentricity(obs, ref, cfg.camera, cfg.adjustment, diameter_m,
                                            first=first)
    c = corr.corrected
    layout = result.layout
    fallback = TargetNormals(facing_cameras(result.state.points, layout.obs_point,
                                            result.state.centre[layout.obs_image]),
                             np.ones(layout.n_points, bool))  # used as if from a plane
    rough = eccentricity_offsets(result, obs, diameter_m, fallback).offsets_px
    slope = float((error * bias).sum() / (bias**2).sum())
    checks = [r.to_json().get("check_points", {}).get("rms_mm", {}) for r in (first, result)]
    return {"d": f"{diameter_m * 1000:.0f} mm", "n": int(c.sum()), "n_obs": len(obs),
            "bias_before": (_rms(bias[c]), _max(bias[c])),
            "bias_after": (_rms(bias[c] - corr.offsets_px[c]),
                           _max(bias[c] - corr.offsets_px[c])),
            "fallback": _rms(bias[c] - rough[c]),
            "measured": (_rms(error), _rms(error - corr.offsets_px)),
            "slope": slope, "sigma0": (first.sigma0_px, result.sigma0_px),
            "check_mm": [float(np.sqrt(sum(v**2 for v in ch.values()))) if ch else float("nan")
                         for ch in checks],
            "rounds": corr.rounds, "normals": corr.normals,
            "measured_d": corr.measured_diameter_m}


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def cost_rows():
    """CPU s of the 60-image hall block (tests.blocks.hall_block, the large block of
    bench_adjust) adjusted in-process with data snooping, with the correction off and auto,
    and of the correction's parts: (rows, CPU s of the corrected re-adjustment)."""
    from threadpoolctl import threadpool_limits

    from pipeline.adjust import eccentricity
    from tests.blocks import hall_block

    hall = hall_block(np.random.default_rng(0))
    settings = config.AdjustmentConfig()
    spent = {"adjust": [], "offsets": []}

    def timed(name, fn):
        def run(*args, **kwargs):
            start = time.process_time()
            out = fn(*args, **kwargs)
            spent[name].append(time.process_time() - start)
            return out
        return run

    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for mode in ("off", "auto"):
            patched = (eccentricity.adjust, eccentricity.eccentricity_offsets)
            eccentricity.adjust = timed("adjust", patched[0])
            eccentricity.eccentricity_offsets = timed("offsets", patched[1])
            start = time.process_time()
            try:
                result, corr, _ = eccentricity.adjust_block(
                    hall.observations, hall.reference, hall.camera, settings,
                    config.TargetsConfig(eccentricity=mode))
            finally:
                eccentricity.adjust, eccentricity.eccentricity_offsets = patched
            total = time.process_time() - start
            rows.append([mode, f"{total:.1f}", " + ".join(f"{t:.1f}" for t in spent["adjust"]),
                         " + ".join(f"{t:.1f}" for t in spent["offsets"]) or "-",
                         len(result.outliers), f"{result.sigma0_px:.6f}",
                         f"{corr.to_json()['rms_px']:.5f}" if corr else "-",
                         corr.rounds if corr else "-"])
            spent = {"adjust": [], "offsets": []}
    return rows


def main():
    rows = [evaluate(d) for d in DIAMETERS_M]
    table = _table(
        ["disc d", "d from the disc images", "obs", "bias before RMS / max px",
         "bias after RMS / max px",
         "after, normals facing the cameras, RMS px", "measured - truth RMS px, before / "
         "after", "slope", "sigma0 px before / after",
         "check points 3-D RMS mm before / after", "rounds", "targets on a plane / not"],
        [[r["d"], f"{r['measured_d'] * 1000:.1f} mm", f"{r['n']}/{r['n_obs']}",
          "{:.4f} / {:.4f}".format(*r["bias_before"]), "{:.5f} / {:.5f}".format(*r["bias_after"]),
          f"{r['fallback']:.4f}",
          "{:.4f} / {:.4f}".format(*r["measured"]), f"{r['slope']:.2f}",
          "{:.4f} / {:.4f}".format(*r["sigma0"]), "{:.3f} / {:.3f}".format(*r["check_mm"]),
          r["rounds"], f"{r['normals']['plane']} / {r['normals']['none']}"] for r in rows])
    worst = max(r["bias_after"][0] for r in rows)
    return "\n".join([
        "## Eccentricity correction (targets.eccentricity: auto)", "",
        f"Rendered blocks of configs/synth_full.yaml (4500 x 3000 px, 8 um, the paper's lens) "
        f"with the disc diameter changed, images {', '.join(f'img_{k:02d}' for k in IMAGES)} "
        f"only, {LAYOUT['n_targets']} targets on rings {LAYOUT['ring_step_deg']:g} deg apart "
        "(so that 60 mm targets fit). Bias: the true eccentricity of the measured "
        "observations (truth geometry and normals) before, what remains of it after the "
        "correction from the adjusted geometry and estimated normals. Measured - truth: the "
        "detector's centres against truth/observations.csv, noise included. Slope: the "
        "measured error regressed on the true eccentricity (1: the detector measures the "
        "centroid of the disc image the correction models). The column with normals facing the "
        "cameras shows what that fallback would leave: no better than none, so targets off "
        "any local plane stay uncorrected.", "",
        table, "",
        f"Target: bias after at most 0.01 px RMS at every size: worst {worst:.5f} px.", "",
        "Cost on the 60-image hall block of bench_adjust (25,000 points, 90,000 observations, "
        "0.1 px noise, small discs: corrections of a few thousandths of a pixel), in-process, "
        "data snooping on, one BLAS thread. The corrected adjustment starts from the first "
        "one's solution and keeps its outlier decisions (snooping only tests the corrected "
        "residuals); the convergence test recomputes the 4,096 largest corrections:", "",
        _table(["eccentricity", "CPU s in all", "adjustments CPU s", "corrections CPU s",
                "outliers", "sigma0 px", "corrections RMS px", "rounds"], cost_rows()), ""])
