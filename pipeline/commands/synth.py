"""`fisheye synth CONFIG --out DIR`: render a synthetic calibration block with its truth."""

import sys

from pipeline.commands import config_arguments


def add_arguments(parser):
    config_arguments(parser)


def main(args):
    from pipeline.synth.block import write_block
    from pipeline.synth.config import load_synth_config

    cfg = load_synth_config(args.config)
    out = args.out or cfg.output.dir
    if cfg.charuco is not None:  # a ChArUco board in front of the lens instead of the room
        from pipeline.synth.charuco import write_charuco_block as write_block
    folder = write_block(cfg, out, log=lambda line: print(line, file=sys.stderr, flush=True))
    print(folder)
    return 0
