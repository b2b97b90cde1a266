"""Run the comparison for a config and write comparison.csv, comparison.md and a table."""

import sys

from pipeline import io, results
from pipeline.report.tables import COMPARISON_COLUMNS, comparison_markdown
from pipeline.workflow.compare import run_comparison


def write_comparison(cfg, observations, reference, out_dir, adjust, stream=sys.stdout):
    outcome, resection_image = run_comparison(
        observations, reference, cfg.camera, cfg.adjustment, adjust,
        models=cfg.compare.models, adjustments=cfg.compare.adjustments,
        resection_image=cfg.compare.resection_image)
    io.write_csv(out_dir / "comparison.csv", COMPARISON_COLUMNS,
                 ([row[c] for c in COMPARISON_COLUMNS] for row in outcome.rows))
    text = (f"# Model comparison\n\nSpatial resection on image {resection_image}; "
            f"{len(observations)} observations in {len(observations.image_names())} images.\n\n"
            + comparison_markdown(outcome.rows))
    io.atomic_write(out_dir / "comparison.md", lambda handle: handle.write(text))
    print(text, file=stream)
    for (adjustment, model, pset), result in outcome.results.items():
        results.write(out_dir / "compare" / f"{adjustment}_{model}_{pset}.json", result)
    return outcome
