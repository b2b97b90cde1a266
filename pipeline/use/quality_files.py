"""Files of `fisheye uncertainty` and `fisheye diff` (docs/uncertainty.md): uncertainty.csv /
.png, diff.csv / .json / .png, and the cameras diff reads (results, camera files, exports)."""

from pathlib import Path

import numpy as np

from pipeline import io
from pipeline.camera import Camera
from pipeline.errors import InputError
from pipeline.quality.grid import default_field_deg
from pipeline.report.maps import diff_figure, save_png, uncertainty_figure

UNCERTAINTY_HEADER = ("u", "v", "std_px", "std_u_px", "std_v_px")


def observed_uv(results_path):
    """u, v of observations.csv beside results.json (the run folder), else None."""
    path = Path(results_path).with_name("observations.csv")
    if not path.is_file():
        return None
    try:
        return io.read_observations(path).uv_px
    except InputError:
        return None  # the overlay is a courtesy; a damaged file does not stop the map


def write_uncertainty(out_dir, umap, sensor, observed=None, label=""):
    """uncertainty.csv and uncertainty.png in out_dir; returns their paths."""
    out_dir = Path(out_dir)
    csv_path = out_dir / "uncertainty.csv"
    io.write_csv(csv_path, UNCERTAINTY_HEADER, umap.rows())
    where = "at infinity" if umap.distance_m is None else f"at {umap.distance_m:g} m"
    title = (f"{label}projection std {where}:\nmedian {np.median(umap.std_px):.3g} px, "
             f"max {umap.std_px.max():.3g} px (field {umap.field_deg:.0f} deg)")
    grid = umap.grid
    fig = uncertainty_figure(grid.u, grid.v, grid.image(umap.std_px), sensor.width_px,
                             sensor.height_px, observed, title)
    return csv_path, save_png(fig, out_dir / "uncertainty.png")


def load_any_camera(path):
    """(camera, calibrated field in deg or None) of a results/camera JSON or an export."""
    # Here, not at the top: the readers import OpenCV and scipy, which the uncertainty map
    # does not need (it starts in about half the time without them).
    from pipeline.use.camera_file import load_cameras
    from pipeline.use.foreign import read_colmap, read_foreign_yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file; give a results.json, camera file or export")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        camera = read_foreign_yaml(path)
        return camera, camera.max_incidence_deg
    if suffix == ".txt":
        return read_colmap(path), None
    cameras = load_cameras(path)
    return cameras.common, cameras.max_incidence_deg


def diff_field_deg(max_incidence_deg, loaded):
    """The option, else the smaller calibrated field, else what A's model images."""
    if max_incidence_deg is not None:
        return max_incidence_deg
    fields = [field for _, field in loaded if field is not None]
    if fields:
        return min(fields)
    camera = loaded[0][0]
    return default_field_deg(camera.model, None) if isinstance(camera, Camera) else 89.0


def write_diff(out_dir, dmap, camera_a, label=""):
    """diff.csv, diff.json and diff.png in out_dir; returns the PNG's path."""
    out_dir = Path(out_dir)
    ok = dmap.valid
    io.write_csv(out_dir / "diff.csv", ("u", "v", "diff_px"),
                 np.column_stack([dmap.grid.uv[ok], dmap.diff_px[ok]]))
    io.write_json(out_dir / "diff.json", dmap.summary())
    title = (f"{label}projection difference: RMS {dmap.rms_px:.3g} px, max {dmap.max_px:.3g} px\n"
             f"(field {dmap.field_deg:.0f} deg, rotation {dmap.rotation_deg:.3g} deg)")
    fig = diff_figure(dmap.grid.u, dmap.grid.v, dmap.grid.image(dmap.diff_px),
                      camera_a.width_px, camera_a.height_px, title)
    return save_png(fig, out_dir / "diff.png")
