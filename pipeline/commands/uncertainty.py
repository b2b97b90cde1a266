"""`fisheye uncertainty RESULTS.json [--distance M] [--out DIR]`: the projection uncertainty
map (docs/uncertainty.md): uncertainty.csv and uncertainty.png."""

from pathlib import Path

from pipeline.commands import check_map_arguments, map_arguments


def add_arguments(parser):
    parser.add_argument("results", metavar="RESULTS.json")
    parser.add_argument("--distance", type=float, metavar="M",
                        help="a point at M metres, moved also by the pose covariance "
                             "(default: at infinity, camera parameters only)")
    map_arguments(parser)


def main(args):
    import numpy as np

    from pipeline import results as results_file
    from pipeline.quality.uncertainty import uncertainty_map
    from pipeline.use.quality_files import observed_uv, write_uncertainty
    from pipeline.workflow.outputs import register_export

    check_map_arguments(args)
    results = results_file.read(args.results)
    umap = uncertainty_map(results, args.grid, args.distance, args.max_incidence_deg,
                           where=str(args.results))
    out = Path(args.out) if args.out else Path(args.results).parent
    csv_path, png_path = write_uncertainty(out, umap, results.camera, observed_uv(args.results))
    for written in (csv_path, png_path):  # derived from this calibration: a rerun removes them
        register_export(args.results, written)
    inside = umap.grid.incidence_deg <= (results.max_incidence_deg or 180.0)
    calibrated = umap.std_px[inside] if inside.any() else umap.std_px
    print(f"{csv_path}: {len(umap.std_px)} grid pixels; projection std median "
          f"{np.median(calibrated):.4f} px, max {calibrated.max():.4f} px inside the "
          f"calibrated field, max {umap.std_px.max():.4f} px up to {umap.field_deg:.1f} deg")
    print(f"{png_path}: contour map")
    return 0
