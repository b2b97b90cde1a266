"""`fisheye adjust CONFIG [--out DIR]`: input.observations + input.reference -> results.json
and points.csv.

Without input.reference the block is bootstrapped from its observations
(pipeline.adjust.unsurveyed, docs/unsurveyed.md), scaled by input.distances if given; with
input.boards it is adjusted on the boards (pipeline.boards.block).

results.json (docs/conventions.md, compact JSON) and points.csv (the adjusted points in the
reference.csv form) are written atomically beside config.effective.yaml, and only for a
converged adjustment: stale ones from an earlier run are removed first.
"""

import logging
from pathlib import Path

from pipeline import config, io, results
from pipeline.commands import config_arguments
from pipeline.errors import ConfigError
from pipeline.limits import check_adjustment, check_observation_file

log = logging.getLogger(__name__)


def _input(cfg, key):
    path = getattr(cfg.input, key)
    if not path:
        raise ConfigError(f"input.{key} is not set; give the csv file to adjust")
    return path


def add_arguments(parser):
    config_arguments(parser)


def main(args):
    from pipeline.adjust.eccentricity import adjust_block, with_eccentricity

    cfg = config.load(args.config)
    out_dir = Path(args.out) if args.out else Path(cfg.output.dir)
    check_observation_file(_input(cfg, "observations"), cfg.memory_gb)  # before reading it
    observations = io.read_observations(_input(cfg, "observations"))
    reference = io.read_reference(cfg.input.reference) if cfg.input.reference else None
    if cfg.targets.charuco is not None:  # the board's layout is the reference
        from pipeline.workflow.charuco_run import board_setup

        cfg, reference = board_setup(cfg, reference)
    distances = io.read_distances(cfg.input.distances) \
        if cfg.input.distances and reference is None and not cfg.input.boards else None
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in ("results.json", "points.csv"):
        (out_dir / name).unlink(missing_ok=True)
    check_adjustment(len(observations), cfg.memory_gb)
    if reference is None and cfg.input.boards:  # boards of known layout, points.csv
        from pipeline.boards.block import adjust_on_boards
        from pipeline.boards.table import read_boards

        outcome = adjust_on_boards(observations, read_boards(cfg.input.boards), cfg.camera,
                                   cfg.adjustment, targets=cfg.targets)
        result, typed = outcome.result, outcome.results
        io.write_reference(out_dir / "points.csv", outcome.points)
    elif reference is None:  # no survey: bootstrapped from the coded targets, points.csv
        from pipeline.adjust.unsurveyed import adjust_unsurveyed

        outcome = adjust_unsurveyed(observations, cfg.camera, cfg.adjustment, distances,
                                    targets=cfg.targets)
        result, typed = outcome.result, outcome.results
        io.write_reference(out_dir / "points.csv", outcome.points)
    else:
        result, correction, _ = adjust_block(observations, reference, cfg.camera,
                                             cfg.adjustment, cfg.targets)
        typed = with_eccentricity(result, correction)
        results.write_points(out_dir / "points.csv", typed)
    results.write(out_dir / "results.json", typed)
    config.dump(cfg, out_dir / "config.effective.yaml")
    ecc = "" if typed.eccentricity is None else \
        f", eccentricity RMS {typed.eccentricity['rms_px']:.4f} px corrected"
    print(f"adjust: {cfg.adjustment.mode} {cfg.camera.model}, sigma0 {result.sigma0_px:.4f} px, "
          f"{len(result.outliers)} outliers removed, {len(result.warnings)} warnings{ecc} -> "
          f"{out_dir / 'results.json'}")
    return 0
