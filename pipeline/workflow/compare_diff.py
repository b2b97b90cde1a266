"""How far each compared model projects from the best one, in pixels (docs/uncertainty.md).

Within one adjustment and parameter set the best model is the converged one with the lowest
sigma0; every other converged model gets the RMS and max of `fisheye diff` against it over the
field both calibrated (the smaller max_incidence_deg of the two), on a GRID x GRID pixel grid.
comparison.csv carries them as extra columns diff_rms_px, diff_max_px, diff_to.
"""

import logging
import math

from pipeline.errors import InputError
from pipeline.quality.diff import projection_diff

log = logging.getLogger(__name__)

GRID = 30
DIFF_COLUMNS = ("diff_rms_px", "diff_max_px", "diff_to")


def _field(a, b):
    fields = [r.max_incidence_deg for r in (a, b) if r.max_incidence_deg]
    return min(fields) if fields else 89.0


def add_projection_differences(rows, results, grid=GRID):
    """Fill DIFF_COLUMNS of the comparison rows in place (results: {key: Results}); returns
    {(adjustment, model, parameter_set): DiffMap} of every model diffed against its best."""
    maps = {}
    groups = {}
    for row in rows:
        row.update(diff_rms_px=math.nan, diff_max_px=math.nan, diff_to="")
        key = (row["adjustment"], row["model"], row["parameter_set"])
        if row["converged"] and key in results:
            groups.setdefault((row["adjustment"], row["parameter_set"]), []).append(row)
    for (adjustment, pset), members in groups.items():
        best = min(members, key=lambda r: r["sigma0_px"])
        best_results = results[(adjustment, best["model"], pset)]
        best_camera = best_results.camera_model()
        best.update(diff_rms_px=0.0, diff_max_px=0.0, diff_to=best["model"])
        for row in members:
            if row is best:
                continue
            other = results[(adjustment, row["model"], pset)]
            try:
                dmap = projection_diff(best_camera, other.camera_model(),
                                       _field(best_results, other), grid)
            except InputError as exc:  # a model that images none of the best one's field
                log.warning("compare diff %s %s %s: %s", adjustment, row["model"], pset, exc)
                continue
            row.update(diff_rms_px=dmap.rms_px, diff_max_px=dmap.max_px, diff_to=best["model"])
            maps[(adjustment, row["model"], pset)] = dmap
    return maps


def diff_markdown(rows):
    """Per adjustment: parameter sets down, models across, 'RMS / max' px from the best."""
    from pipeline.report.tables import ADJUSTMENT_TITLES, PARAMETER_SETS, markdown

    parts = []
    for adjustment in ADJUSTMENT_TITLES:
        subset = [r for r in rows if r["adjustment"] == adjustment]
        if not subset:
            continue
        models = list(dict.fromkeys(r["model"] for r in subset))
        lookup = {(r["model"], r["parameter_set"]): r for r in subset}
        body = []
        for pset in PARAMETER_SETS:
            cells = [lookup.get((m, pset)) for m in models]
            if any(c is not None for c in cells):
                body.append([pset] + [_cell(c) for c in cells])
        parts.append(f"### {adjustment}: projection difference from the best model, RMS / max "
                     f"[px]\n\n{markdown(['parameters'] + models, body)}\n")
    return "\n".join(parts)


def _cell(row):
    if row is None or not row.get("diff_to"):
        return "-"
    if row["model"] == row["diff_to"]:
        return "best"
    return f"{row['diff_rms_px']:.3f} / {row['diff_max_px']:.3f}"

