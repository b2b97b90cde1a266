"""The quality maps a run's report shows (docs/uncertainty.md): the uncertainty map of the run
and, for compare runs, each model's difference map from the best one."""

import logging

from pipeline.errors import InputError
from pipeline.quality.uncertainty import uncertainty_map

log = logging.getLogger(__name__)


def report_diff_maps(outcome, adjustment="bundle", parameter_set="+A"):
    """[(label, DiffMap)] of the report: each model of one comparison cell against the best."""
    rows = [r for r in outcome.rows if r["adjustment"] == adjustment
            and r["parameter_set"] == parameter_set and r.get("diff_to")
            and r["model"] != r["diff_to"]]
    return [(f"{r['model']} vs {r['diff_to']}",
             outcome.diff_maps[(adjustment, r["model"], parameter_set)]) for r in rows
            if (adjustment, r["model"], parameter_set) in outcome.diff_maps]


def run_uncertainty(results, grid=40):
    """The uncertainty map of a run's results for its report; None (logged) if not possible."""
    try:
        return uncertainty_map(results, grid)
    except InputError as exc:
        log.warning("uncertainty map: %s", exc)
        return None
