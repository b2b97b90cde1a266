"""`fisheye uncertainty RESULTS.json [--distance M] [--out DIR]`: the projection uncertainty
map (docs/uncertainty.md): uncertainty.csv (u, v, std_px, std_u_px, std_v_px) and
uncertainty.png, a contour map with the observed points of observations.csv beside
RESULTS.json overlaid where that file exists."""

from pathlib import Path

import numpy as np

from pipeline import io
from pipeline.errors import InputError
from pipeline.quality.uncertainty import uncertainty_map
from pipeline.report.maps import save_png, uncertainty_figure
from pipeline.use.options import check_map_options

HEADER = ("u", "v", "std_px", "std_u_px", "std_v_px")


def observed_uv(results_path):
    """u, v of observations.csv beside results.json (the run folder), else None."""
    path = Path(results_path).with_name("observations.csv")
    if not path.is_file():
        return None
    try:
        return io.read_observations(path).uv_px
    except InputError:
        return None  # the overlay is a courtesy; a damaged file does not stop the map


def write_uncertainty(out_dir, umap, camera_info, observed=None, label=""):
    """uncertainty.csv and uncertainty.png in out_dir; returns their paths."""
    out_dir = Path(out_dir)
    csv_path = out_dir / "uncertainty.csv"
    io.write_csv(csv_path, HEADER, umap.rows())
    where = "at infinity" if umap.distance_m is None else f"at {umap.distance_m:g} m"
    title = (f"{label}projection std {where}:\nmedian {np.median(umap.std_px):.3g} px, "
             f"max {umap.std_px.max():.3g} px (field {umap.field_deg:.0f} deg)")
    grid = umap.grid
    fig = uncertainty_figure(grid.u, grid.v, grid.image(umap.std_px), camera_info["width_px"],
                             camera_info["height_px"], observed, title)
    return csv_path, save_png(fig, out_dir / "uncertainty.png")


def main(args):
    check_map_options(args)
    results = io.read_json(args.results)
    if not isinstance(results, dict) or "camera" not in results:
        raise InputError(f"{args.results}: not a results.json (no 'camera'); give the "
                         "results.json of fisheye adjust or run")
    umap = uncertainty_map(results, args.grid, args.distance, args.max_incidence_deg,
                           where=str(args.results))
    out = Path(args.out) if args.out else Path(args.results).parent
    csv_path, png_path = write_uncertainty(out, umap, results["camera"],
                                           observed_uv(args.results))
    inside = umap.grid.incidence_deg <= (results.get("max_incidence_deg") or 180.0)
    calibrated = umap.std_px[inside] if inside.any() else umap.std_px
    print(f"{csv_path}: {len(umap.std_px)} grid pixels; projection std median "
          f"{np.median(calibrated):.4f} px, max {calibrated.max():.4f} px inside the "
          f"calibrated field, max {umap.std_px.max():.4f} px up to {umap.field_deg:.1f} deg")
    print(f"{png_path}: contour map")
    return 0
