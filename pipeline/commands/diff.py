"""`fisheye diff A B [--out DIR]`: projection difference of two calibrations of one lens
(docs/uncertainty.md): diff.csv, diff.json and diff.png. A and B are results.json files, our
camera files or exports read back (OpenCV YAML, Kalibr camchain YAML, COLMAP cameras.txt)."""

from pathlib import Path

from pipeline.commands import check_map_arguments, map_arguments


def add_arguments(parser):
    parser.add_argument("results_a", metavar="RESULTS_A.json",
                        help="results.json, camera file or an export (docs/uncertainty.md)")
    parser.add_argument("results_b", metavar="RESULTS_B.json")
    map_arguments(parser)


def main(args):
    from pipeline.quality.diff import projection_diff
    from pipeline.use.quality_files import diff_field_deg, load_any_camera, write_diff
    from pipeline.workflow.outputs import register_export

    check_map_arguments(args)
    loaded = [load_any_camera(args.results_a), load_any_camera(args.results_b)]
    field = diff_field_deg(args.max_incidence_deg, loaded)
    dmap = projection_diff(loaded[0][0], loaded[1][0], field, args.grid)
    out = Path(args.out) if args.out else Path(args.results_a).parent
    png = write_diff(out, dmap, loaded[0][0])
    for results_path in (args.results_a, args.results_b):  # a rerun of either removes them
        for written in (out / "diff.csv", png):
            register_export(results_path, written)
    s = dmap.summary()
    print(f"{out / 'diff.csv'}: {s['n_pixels']} grid pixels up to {s['max_incidence_deg']:.1f} "
          f"deg; RMS {s['rms_px']:.4f} px, max {s['max_px']:.4f} px (in A's pixels), "
          f"rotation between the camera frames {s['rotation_deg']:.4f} deg")
    if s["n_not_imaged_by_b"]:
        print(f"note: {s['n_not_imaged_by_b']} grid pixel(s) of A are rays B does not image; "
              "left out")
    print(f"{png}: heat map")
    return 0
