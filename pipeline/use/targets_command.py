"""`fisheye targets CONFIG.yaml [--out DIR]`: printable sheets of the configured targets.

Which ids: --ids, else the ids of input.reference if the config names one, else the coded
ids 0..--count-1. Ids that are marker ids of targets.dictionary get their ArUco marker.
"""

from pathlib import Path

from pipeline import config
from pipeline.errors import InputError
from pipeline.io import read_reference
from pipeline.use.sheets import write_sheets
from pipeline.use.targets import TargetDesign, parse_ids


def choose_ids(args, cfg):
    if args.ids:
        return parse_ids(args.ids)
    if cfg.input.reference:
        return read_reference(cfg.input.reference).ids
    if args.count < 1:
        raise InputError(f"--count {args.count}: print at least one target")
    return tuple(str(i) for i in range(args.count))


def main(args):
    cfg = config.load(args.config)
    design = TargetDesign.from_config(cfg.targets)
    if not 10.0 <= args.dpi <= 2400.0:
        raise InputError(f"--dpi {args.dpi}: give a resolution between 10 and 2400")
    ids = choose_ids(args, cfg)
    out_dir = Path(args.out) if args.out else Path(cfg.output.dir)
    files = write_sheets(ids, design, args.page, args.dpi, out_dir)
    coded = sum(p.coded for p in files.placements)
    print(f"{len(ids)} target(s) ({coded} coded) on {len(files.pngs)} page(s) of "
          f"{files.page_mm[0]:g} x {files.page_mm[1]:g} mm -> {files.pdf}, "
          f"{len(files.pngs)} PNG at {args.dpi:g} dpi, {files.csv.name}")
    return 0
