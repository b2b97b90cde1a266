"""`fisheye targets CONFIG.yaml [--out DIR]`: printable sheets of the configured targets.

Which ids: --ids, else the ids of input.reference if the config names one, else the coded
ids 0..--count-1. Ids that are marker ids of targets.dictionary get their ArUco marker.
With --board N: N board sheets instead (a dense grid of uncoded dots with coded targets among
them, docs/unsurveyed.md, Boards) and boards.csv, their layout for input.boards.
"""

from pathlib import Path

from pipeline import config
from pipeline.commands import config_arguments
from pipeline.errors import InputError
from pipeline.io import read_reference


def add_arguments(parser):
    config_arguments(parser)
    parser.add_argument("--dpi", type=float, default=300.0, help="PNG resolution [300]")
    parser.add_argument("--page", default="A4",
                        help="A4, A3, A2, A1, A0, letter (either orientation, the one that fits "
                             "more) or WxH in mm, e.g. 500x700 [A4]")
    parser.add_argument("--count", type=int, default=20, metavar="N",
                        help="coded ids 0..N-1, unless input.reference or --ids is given [20]")
    parser.add_argument("--board", type=int, nargs="?", const=1, metavar="N",
                        help="print N board sheets (one board a page) and boards.csv [1]")
    parser.add_argument("--first-marker", type=int, default=0, metavar="ID",
                        help="marker id of the first board sheet's first coded target [0]")
    parser.add_argument("--ids", metavar="LIST",
                        help="ids to print, e.g. 0-9,15,20-23 (overrides input.reference)")


def choose_ids(args, cfg):
    from pipeline.use.targets import parse_ids

    if args.ids:
        return parse_ids(args.ids)
    if cfg.input.reference:
        return read_reference(cfg.input.reference).ids
    if args.count < 1:
        raise InputError(f"--count {args.count}: print at least one target")
    return tuple(str(i) for i in range(args.count))


def main(args):
    from pipeline.use.sheets import write_sheets
    from pipeline.use.targets import TargetDesign

    cfg = config.load(args.config)
    design = TargetDesign.from_config(cfg.targets)
    if not 10.0 <= args.dpi <= 2400.0:
        raise InputError(f"--dpi {args.dpi}: give a resolution between 10 and 2400")
    out_dir = Path(args.out) if args.out else Path(cfg.output.dir)
    if args.board is not None:
        return _boards(args, design, out_dir)
    ids = choose_ids(args, cfg)
    files = write_sheets(ids, design, args.page, args.dpi, out_dir)
    coded = sum(p.coded for p in files.placements)
    print(f"{len(ids)} target(s) ({coded} coded) on {len(files.pngs)} page(s) of "
          f"{files.page_mm[0]:g} x {files.page_mm[1]:g} mm -> {files.pdf}, "
          f"{len(files.pngs)} PNG at {args.dpi:g} dpi, {files.csv.name}")
    return 0


def _boards(args, design, out_dir):
    from pipeline.use.board_sheets import write_board_sheets

    if args.board < 1:
        raise InputError(f"--board {args.board}: print at least one sheet")
    if args.first_marker < 0:
        raise InputError(f"--first-marker {args.first_marker}: a marker id is not negative")
    files, pages = write_board_sheets(args.board, design, args.page, args.dpi, out_dir,
                                      args.first_marker)
    n = sum(len(p.ids) for p in pages)
    coded = sum(int(p.coded.sum()) for p in pages)
    print(f"{len(pages)} board sheet(s), {n} targets ({coded} coded), d = {pages[0].d_mm:g} mm, "
          f"on {files.page_mm[0]:g} x {files.page_mm[1]:g} mm -> {files.pdf}, "
          f"{len(files.pngs)} PNG at {args.dpi:g} dpi, {files.csv.name} (input.boards)")
    return 0
