"""`fisheye compare CONFIG [--out DIR]`: the paper's model-by-parameter-set tables."""

from pipeline import config
from pipeline.commands import config_arguments


def add_arguments(parser):
    config_arguments(parser)


def main(args):
    from pipeline.workflow import stages
    from pipeline.workflow.compare import without_outliers
    from pipeline.workflow.compare_output import write_comparison
    from pipeline.workflow.run import adjust_results, adjust_run, output_dir

    cfg = config.load(args.config)
    out_dir = output_dir(cfg, args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    reference = stages.read_reference(cfg)
    measured = stages.measure(cfg, out_dir, reference=reference)
    # The configured adjustment first, as a run does it: it finds the gross errors once for
    # all comparison runs and corrects the eccentricity they all see.
    results, adjusted = adjust_run(measured.observations, reference, cfg)
    write_comparison(cfg, without_outliers(adjusted, results), reference, out_dir,
                     adjust_results)
    print(f"comparison: {out_dir / 'comparison.csv'}")
    return 0
