"""`fisheye detect CONFIG [--out DIR]`: every image of input.images -> observations.csv.

The files are those of pipeline.workflow.measure: observations.csv, detections.csv and
overlays/ in the output folder. Each finished image is kept in out/.cache/detect-<key>/images
(the archive `fisheye run` uses), so a rerun after an interruption measures only what is left.
"""

import sys
from pathlib import Path

from pipeline import config
from pipeline.commands import config_arguments
from pipeline.errors import InputError


def add_arguments(parser):
    config_arguments(parser)


def _line(res):
    s = res.summary
    return (f"{res.name}: found {s['found']}, coded {s['coded']}, uncoded {s['uncoded']}, "
            f"unmatched {s['unmatched']}, rejected {s['rejected']}"
            + (f" ({s['message']})" if s.get("message") else ""))


def main(args):
    from pipeline.workflow.archive import ImageArchive
    from pipeline.workflow.cache import StageCache
    from pipeline.workflow.measure import detect_to_folder
    from pipeline.workflow.stages import detection_key

    cfg = config.load(args.config)
    out = Path(args.out) if args.out else Path(cfg.output.dir)
    if not cfg.input.images:
        raise InputError("config input: set images (a folder or glob) to detect targets in")
    kept = StageCache(out / ".cache").resume("detect", detection_key(cfg))
    measurement = detect_to_folder(cfg, out, archive=ImageArchive(kept / "images"))
    for res in measurement.images:
        if res.error:
            print(f"{res.name}: FAILED: {res.error}", file=sys.stderr)
        else:
            print(_line(res))
    n_obs = len(measurement.observations)
    print(f"observations: {n_obs} in {out / 'observations.csv'}")
    if not n_obs:
        raise InputError("no target was identified in any image; see detections.csv and the "
                         "overlays")
    return 0
