"""`fisheye compare` gains each model's projection difference from the best one."""

import math

import numpy as np

from bench.uncertainty_mc import block
from pipeline.config import AdjustmentConfig
from pipeline.workflow.compare import run_comparison
from pipeline.workflow.compare_diff import add_projection_differences, diff_markdown
from pipeline.workflow.run import adjust_results


def test_compare_rows_carry_the_difference_from_the_best_model():
    b = block("equisolid", 190, np.random.default_rng(2), 0.1, n_points=100)
    outcome, _ = run_comparison(b.observations, b.reference, b.camera, AdjustmentConfig(),
                                adjust_results, models=("equidistant", "equisolid"),
                                adjustments=("bundle",))
    maps = add_projection_differences(outcome.rows, outcome.results, grid=20)
    rows = {(r["model"], r["parameter_set"]): r for r in outcome.rows}
    for pset in ("io", "+A", "+B", "+C"):
        truth, other = rows[("equisolid", pset)], rows[("equidistant", pset)]
        assert truth["diff_to"] == "equisolid" and truth["diff_rms_px"] == 0.0
        # The wrong model differs from the right one; more parameters absorb more of it.
        assert other["diff_rms_px"] > 0 and other["diff_max_px"] >= other["diff_rms_px"]
        assert ("bundle", "equidistant", pset) in maps
    assert rows[("equidistant", "io")]["diff_rms_px"] > 10 * rows[("equidistant", "+C")][
        "diff_rms_px"]
    assert not any(math.isnan(r["diff_rms_px"]) for r in outcome.rows)
    assert "best" in diff_markdown(outcome.rows)
