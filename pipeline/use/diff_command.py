"""`fisheye diff A B [--out DIR]`: projection difference of two calibrations of one lens
(docs/uncertainty.md): diff.csv (u, v, diff_px in A's pixels), diff.json (rms_px, max_px,
max_incidence_deg, rotation_deg and more) and diff.png, a heat map.

A and B are results.json files, our camera files (`--to json`, a synth truth/camera.json) or
exports read back (OpenCV YAML, Kalibr camchain YAML, COLMAP cameras.txt camera 1): so a
user sees what an export loses.
"""

from pathlib import Path

import numpy as np

from pipeline import io
from pipeline.camera import Camera
from pipeline.errors import InputError
from pipeline.quality.diff import projection_diff
from pipeline.quality.grid import default_field_deg
from pipeline.report.maps import diff_figure, save_png
from pipeline.use.camera_file import load_cameras
from pipeline.use.foreign import read_colmap, read_foreign_yaml
from pipeline.use.options import check_map_options


def load_any_camera(path):
    """(camera, calibrated field in deg or None) of a results/camera JSON or an export YAML."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file; give a results.json, camera file or export")
    if path.suffix.lower() in (".yaml", ".yml"):
        camera = read_foreign_yaml(path)
        return camera, camera.max_incidence_deg
    if path.suffix.lower() == ".txt":
        return read_colmap(path), None
    cameras = load_cameras(path)
    return cameras.common, cameras.max_incidence_deg


def diff_field_deg(args, loaded):
    """--max-incidence-deg, else the smaller calibrated field, else what A's model images."""
    if args.max_incidence_deg is not None:
        return args.max_incidence_deg
    fields = [field for _, field in loaded if field is not None]
    if fields:
        return min(fields)
    camera = loaded[0][0]
    return default_field_deg(camera.model, None) if isinstance(camera, Camera) else 89.0


def write_diff(out_dir, dmap, camera_a, label=""):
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


def main(args):
    check_map_options(args)
    loaded = [load_any_camera(args.results_a), load_any_camera(args.results_b)]
    field = diff_field_deg(args, loaded)
    dmap = projection_diff(loaded[0][0], loaded[1][0], field, args.grid)
    out = Path(args.out) if args.out else Path(args.results_a).parent
    png = write_diff(out, dmap, loaded[0][0])
    s = dmap.summary()
    print(f"{out / 'diff.csv'}: {s['n_pixels']} grid pixels up to {s['max_incidence_deg']:.1f} "
          f"deg; RMS {s['rms_px']:.4f} px, max {s['max_px']:.4f} px (in A's pixels), "
          f"rotation between the camera frames {s['rotation_deg']:.4f} deg")
    if s["n_not_imaged_by_b"]:
        print(f"note: {s['n_not_imaged_by_b']} grid pixel(s) of A are rays B does not image; "
              "left out")
    print(f"{png}: heat map")
    return 0
