"""Every calibrator on every scenario and seed, the same observations for all; the tables.

Statistics first (`run` -> records), rendering second (`*_table`), so tests can check the
numbers without parsing markdown.
"""

import os
import time
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from bench.peers import opencv_fisheye, opencv_omnidir, ours, scipy_baseline
from bench.peers.accuracy import GridError, HeldOutError, grid_error, grid_limit_deg, held_out_error
from bench.peers.result import Fit, paired_ratio
from bench.peers.scenario import GRID_SPACING_M, SCENARIOS, STATIONS, make_scenario
from bench.peers.single_thread import limit_opencv_threads
from bench.peers.tables import markdown, maximum, median, num, quadratic_mean

SEEDS = (0, 1, 2)
PAPER_SET = ("c", "x0", "y0", "A1", "A2", "A3")
OURS_PAPER = "ours, c x0 y0 A1-A3"


def methods():
    """(name, fit(scenario, starts) -> Fit) of every method, ours first. `starts` are the
    resection start exteriors that the scipy baseline (and ours, timed a second way) get."""
    return (
        (ours.METHOD, lambda s, starts: ours.fit(s, starts=starts)),
        (OURS_PAPER, lambda s, starts: ours.fit(s, parameters=PAPER_SET, method=OURS_PAPER)),
        (opencv_fisheye.METHOD, lambda s, starts: opencv_fisheye.fit(s)),
        (opencv_omnidir.METHOD, lambda s, starts: opencv_omnidir.fit(s)),
        (scipy_baseline.METHOD, lambda s, starts: scipy_baseline.fit(s, starts=starts)),
    )


@dataclass(frozen=True)
class Record:
    scenario: str
    seed: int
    fit: Fit
    grid: GridError | None
    held: HeldOutError | None


def evaluate(scenario, fit):
    if not fit.ok or fit.project_rays is None:
        return Record(scenario.spec.name, scenario.seed, fit, None, None)
    grid = grid_error(fit.project_rays, scenario.truth, grid_limit_deg(scenario.spec.fov_deg))
    return Record(scenario.spec.name, scenario.seed, fit, grid, held_out_error(fit, scenario))


def run(seeds=SEEDS, scenarios=tuple(SCENARIOS), chosen=None, **scenario_kwargs):
    """Records of every (scenario, seed, method); `chosen` names a subset of methods."""
    records = []
    for name in scenarios:
        for seed in seeds:
            scenario = make_scenario(name, seed, **scenario_kwargs)
            starts, errors = scipy_baseline.start_exteriors(scenario)
            starts = None if errors else starts
            fits = {method: fit(scenario, starts) for method, fit in methods()
                    if chosen is None or method in chosen}
            records += [evaluate(scenario, f) for f in fits.values()]
            mine = fits.get(ours.METHOD)
            fisheye = fits.get(opencv_fisheye.METHOD)
            if mine is not None and mine.ok and fisheye is not None and fisheye.ok:
                # End to end, both from their own start values, alternated in one run.
                fisheye_call = opencv_fisheye.calibrate_call(
                    scenario, fisheye.extra["max_incidence_deg"])[0]
                mine.extra["paired_speedup_vs_fisheye"] = paired_ratio(
                    ours.adjust_call(scenario), fisheye_call)
            if starts is not None and mine is not None and mine.ok:
                scipy_call = scipy_baseline.solve_call(scenario, starts)
                mine.extra["paired_speedup_vs_scipy"] = paired_ratio(
                    ours.adjust_call(scenario, starts=starts), scipy_call)
                # The same job as scipy's: one adjustment, no data snooping.
                mine.extra["paired_speedup_same_job"] = paired_ratio(
                    ours.adjust_call(scenario, starts=starts, outlier_rejection=False),
                    scipy_call)
    return records


def _select(records, scenario, method):
    return [r for r in records if r.scenario == scenario and r.fit.method == method]


def _note(recs):
    """Why a method failed or what it could not take, from its first seeds."""
    notes = []
    failures = sorted({r.fit.message for r in recs if not r.fit.ok})
    notes += [f"failed: {m}" for m in failures[:2]]
    ok = [r.fit for r in recs if r.fit.ok]
    if ok:
        dropped = {k: sum(f.dropped.get(k, 0) for f in ok) // len(ok) for k in ok[0].dropped}
        notes += [f"{v} obs/seed left out ({k})" for k, v in dropped.items() if v]
        if "max_incidence_deg" in ok[0].extra:
            limits = sorted({f.extra["max_incidence_deg"] for f in ok})
            errors = next((f.extra["errors"][0] for f in ok if f.extra["errors"]), "")
            notes.append("fitted rays < " + "/".join(f"{v:g}" for v in limits) + " deg"
                         + (f" (at {errors})" if errors else ""))
        if "xi" in ok[0].extra:
            notes.append("views used " + ", ".join(f.extra["views"] for f in ok)
                         + "; xi " + "/".join(f"{f.extra['xi']:.2f}" for f in ok))
        if "wall_from_start_s" in ok[0].extra:
            notes.append("from the scipy start: "
                         + num(median([f.extra["wall_from_start_s"] for f in ok])) + " s")
        if "sigma0_px" in ok[0].extra:
            notes.append("sigma0 " + "/".join(f"{f.extra['sigma0_px']:.3f}" for f in ok) + " px")
    return "; ".join(notes)


def accuracy_rows(records, scenario):
    rows = []
    for method, _ in methods():
        recs = _select(records, scenario, method)
        if not recs:
            continue
        ok = [r for r in recs if r.fit.ok]
        grid_failed = sum(r.grid.n_failed for r in ok)
        grid_total = sum(r.grid.n_rays for r in ok)
        held_failed = sum(r.held.n_failed for r in ok)
        held_total = sum(r.held.n_points for r in ok)
        rows.append([
            method, f"{len(ok)}/{len(recs)}",
            num(median([r.fit.wall_s for r in ok])),
            num(quadratic_mean([r.fit.rms_px for r in ok])),
            num(quadratic_mean([r.grid.rms_px for r in ok])),
            num(maximum([r.grid.max_px for r in ok])),
            f"{grid_failed}/{grid_total}" if ok else "-",
            num(quadratic_mean([r.held.rms_px for r in ok])),
            f"{held_failed}/{held_total}" if ok else "-",
            _note(recs),
        ])
    return rows


ACCURACY_HEADERS = ("method", "success", "wall s (median)", "reproj. RMS px",
                    "grid RMS px", "grid max px", "grid rays failed",
                    "held-out RMS px (OpenCV: pose per view, ours/scipy: per image)",
                    "held-out failed", "notes")


def accuracy_table(records):
    parts = []
    for scenario in dict.fromkeys(r.scenario for r in records):
        grid = grid_limit_deg(SCENARIOS[scenario].fov_deg)
        parts.append(f"**{scenario}** (ray grid 0..{grid:g} deg)\n\n"
                     + markdown(ACCURACY_HEADERS, accuracy_rows(records, scenario)))
    return "\n\n".join(parts)


def _wall(records, scenario, method):
    return median([r.fit.wall_s for r in _select(records, scenario, method) if r.fit.ok])


def _accuracy(records, scenario, method, key):
    return quadratic_mean([getattr(r, key).rms_px for r in _select(records, scenario, method)
                           if r.fit.ok])


def ratio_band(dofs, level=0.95):
    """Central `level` interval of (observed / predicted grid RMS) over several fits whose
    squared RMS carry `dofs` effective degrees of freedom each: sqrt(chi2_nu / nu)."""
    nu = float(np.nansum(dofs))
    if not nu > 0:
        return float("nan"), float("nan")
    tail = (1 - level) / 2
    return tuple(float(np.sqrt(chi2.ppf(q, nu) / nu)) for q in (tail, 1 - tail))


def _best(records, scenario, method_names, key):
    values = [_accuracy(records, scenario, m, key) for m in method_names]
    return min(values, key=lambda v: v if np.isfinite(v) else np.inf)


def goal_rows(records):
    """Per scenario: is ours more accurate than the OpenCV calibrators (scipy fits our model
    to the same minimum: equal accuracy is expected there), >= 5x faster than scipy (best
    configuration) from the same start, no slower than cv2.fisheye (defaults) end to end,
    both paired, and consistent with its own covariance
    (the grid RMS its parameter covariance predicts; parameter z-scores (estimate - truth) /
    std with RMS ~ 1)?"""
    rows = []
    opencv = (opencv_fisheye.METHOD, opencv_omnidir.METHOD)
    for scenario in dict.fromkeys(r.scenario for r in records):
        mine = [r for r in _select(records, scenario, ours.METHOD) if r.fit.ok]
        if not mine:
            rows.append([scenario] + ["ours failed"] * 7)
            continue
        grid = _accuracy(records, scenario, ours.METHOD, "grid")
        held = _accuracy(records, scenario, ours.METHOD, "held")
        peer_grid = _best(records, scenario, opencv, "grid")
        peer_held = _best(records, scenario, opencv, "held")
        scipy_grid = _accuracy(records, scenario, scipy_baseline.METHOD, "grid")
        speedup = median([r.fit.extra.get("paired_speedup_vs_scipy", np.nan) for r in mine])
        same_job = median([r.fit.extra.get("paired_speedup_same_job", np.nan) for r in mine])
        vs_fisheye = median([r.fit.extra.get("paired_speedup_vs_fisheye", np.nan)
                             for r in mine])
        predicted = quadratic_mean([r.fit.extra.get("predicted_grid_rms_px", np.nan)
                                    for r in mine])
        ratio = grid / predicted
        low, high = ratio_band([r.fit.extra.get("predicted_grid_dof", np.nan) for r in mine])
        z = np.concatenate([r.fit.extra["z"] for r in mine])
        z_rms = float(np.sqrt(np.mean(z**2))) if z.size else float("nan")

        def verdict(good):
            return "yes" if good else "**no**"
        rows.append([
            scenario,
            f"{num(grid)} vs {num(peer_grid)}: {verdict(grid < peer_grid)}",
            f"{num(held)} vs {num(peer_held)}: {verdict(held < peer_held)}",
            f"{num(grid)} vs {num(scipy_grid)}",
            f"defaults {num(speedup)}x: {verdict(speedup >= 5)}; "
            f"same job {num(same_job)}x: {verdict(same_job >= 5)}",
            f"{num(vs_fisheye)}x: {verdict(vs_fisheye >= 1)}",
            f"{num(grid)} vs {num(predicted)}, ratio {num(ratio, 2)} (95 % band "
            f"{num(low, 2)}..{num(high, 2)}): {verdict(low <= ratio <= high)}",
            f"{num(z_rms)} (n={z.size}): {verdict(0.6 <= z_rms <= 1.5)}",
        ])
    return rows


GOAL_HEADERS = ("scenario", "grid RMS px: ours vs best OpenCV",
                "held-out RMS px: ours vs best OpenCV", "grid RMS px: ours vs scipy (same model)",
                "speed vs scipy, same start, paired (>= 5x)",
                "speed vs cv2.fisheye defaults, end to end, paired (>= 1x)",
                "grid RMS px: ours vs predicted by its covariance", "parameter z-score RMS (~1)")


def goal_table(records):
    return markdown(GOAL_HEADERS, goal_rows(records))


def section(seeds=SEEDS):
    """The markdown section of bench_peers: method, accuracy table, goals."""
    start = time.perf_counter()
    records = run(seeds)
    elapsed = time.perf_counter() - start
    return "\n\n".join([
        "## Calibrators side by side",
        f"Synthetic 4 x 5 x 3 m room, targets on ceiling and walls every ~{GRID_SPACING_M} m, "
        f"{len(STATIONS)} stations, noise 0.1 px, ~15 % of the points held out, seeds "
        f"{', '.join(map(str, seeds))}. Every method gets the same observations and the same "
        "known 3D points; the OpenCV calibrators get them as one planar view per room face and "
        "image. RMS values are over seeds; grid and held-out numbers are pixel distances "
        "|uv_fit - uv_truth|, the reprojection RMS is per coordinate. Held-out points are not "
        "compared like with like: an OpenCV calibrator predicts them with the pose of their "
        "planar view (fitted on that face's points of the image, as few as 8), ours and scipy "
        "with the one pose of the whole image. Peers in their best configuration: "
        "scipy with jac_sparsity and x_scale='jac', cv2.fisheye at its default termination "
        "criteria. Speed ratios are paired: the two calls alternate in one run. Wall time: "
        "the fit call only, median of 5, one thread for BLAS and OpenCV; load average at the "
        "start "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores. Method: docs/benchmarks.md.",
        accuracy_table(records),
        "### Goals",
        goal_table(records),
        f"_{len(records)} fits in {elapsed:.0f} s_",
    ]) + "\n"


def detection_section():
    """The detection timing, or one line saying why it could not run."""
    from bench.peers import detection

    try:
        return detection.section()
    except Exception as err:  # a benchmark reports a broken stage instead of dying with it
        return f"## Detection: one full-size image\n\nfailed: {type(err).__name__}: {err}\n"


if __name__ == "__main__":
    limit_opencv_threads()
    print(section())
    print(detection_section())
