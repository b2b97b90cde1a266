"""Run the comparison for a config and write comparison.csv, comparison.md and a table."""

import sys

from pipeline import io, results
from pipeline.report.tables import COMPARISON_COLUMNS, comparison_markdown
from pipeline.workflow.compare import run_comparison
from pipeline.workflow.compare_diff import DIFF_COLUMNS, add_projection_differences, diff_markdown


def write_comparison(cfg, observations, reference, out_dir, adjust, stream=sys.stdout):
    outcome, resection_image = run_comparison(
        observations, reference, cfg.camera, cfg.adjustment, adjust,
        models=cfg.compare.models, adjustments=cfg.compare.adjustments,
        resection_image=cfg.compare.resection_image)
    outcome.diff_maps.update(add_projection_differences(outcome.rows, outcome.results))
    columns = COMPARISON_COLUMNS + DIFF_COLUMNS
    io.write_csv(out_dir / "comparison.csv", columns,
                 ([row[c] for c in columns] for row in outcome.rows))
    text = (f"# Model comparison\n\nSpatial resection on image {resection_image}; "
            f"{len(observations)} observations in {len(observations.image_names())} images.\n\n"
            + comparison_markdown(outcome.rows) + "\n" + diff_markdown(outcome.rows))
    io.atomic_write(out_dir / "comparison.md", lambda handle: handle.write(text))
    print(text, file=stream)
    for (adjustment, model, pset), result in outcome.results.items():
        results.write(out_dir / "compare" / f"{adjustment}_{model}_{pset}.json", result)
    return outcome
