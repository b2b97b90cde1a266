"""`fisheye rectify RESULTS.json INPUT... --view V`: perspective or panoramic views.

Writes <stem>_<view>.<ext> per image into --out (default: rectified/ beside RESULTS.json) and
beside it <stem>_<view>.json: the view (K and R for perspective views; ranges for panoramas)
and, for perspective views, a camera file of the virtual pinhole that this package loads.
"""

import sys
from pathlib import Path

import numpy as np

from pipeline.camera import gon_to_rad, rotation_matrix
from pipeline.errors import InputError
from pipeline.limits import check_view

DEFAULT_ELEVATION = {"cylindrical": (-60.0, 60.0), "equirectangular": (-90.0, 90.0)}


def add_arguments(parser):
    parser.add_argument("results", metavar="RESULTS.json")
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="images or folders")
    parser.add_argument("--view", required=True,
                        choices=("perspective", "cylindrical", "equirectangular"))
    parser.add_argument("--out", metavar="DIR")
    view = parser.add_argument_group("view (degrees, in the fisheye camera frame)")
    view.add_argument("--direction", nargs=2, type=float, default=(0.0, 0.0),
                      metavar=("AZIMUTH", "ELEVATION"),
                      help="viewing direction: azimuth towards the right (+x), elevation "
                           "towards up (+y); 0 0 is the optical axis [0 0]")
    view.add_argument("--roll", type=float, default=0.0, metavar="DEG",
                      help="turn the view about its axis, counter-clockwise [0]")
    view.add_argument("--rotation-gon", nargs=3, type=float, metavar=("OMEGA", "PHI", "KAPPA"),
                      help="instead of --direction/--roll: R (camera <- view) as omega, phi, "
                           "kappa in gon (docs/conventions.md)")
    view.add_argument("--fov", type=float, default=90.0, metavar="DEG",
                      help="perspective: horizontal field of view [90]")
    view.add_argument("--size", nargs=2, type=int, metavar=("W", "H"),
                      help="output size in px [perspective: square, the fisheye's resolution "
                           "on its axis; panoramas: from --px-per-deg]")
    view.add_argument("--azimuth-range", nargs=2, type=float, default=(-90.0, 90.0),
                      metavar=("FROM", "TO"), help="panoramas: azimuth range [-90 90]")
    view.add_argument("--elevation-range", nargs=2, type=float, metavar=("FROM", "TO"),
                      help="panoramas: elevation range [cylindrical -60 60, "
                           "equirectangular -90 90]")
    view.add_argument("--px-per-deg", type=float, metavar="PX",
                      help="panoramas: resolution [the fisheye's on its axis]")
    out = parser.add_argument_group("output")
    out.add_argument("--interpolation", choices=("linear", "cubic", "lanczos"), default="linear",
                     help="cv2.remap interpolation [linear]")
    out.add_argument("--transparent", action="store_true",
                     help="alpha channel, transparent where no source pixel (PNG/TIFF)")
    out.add_argument("--jobs", type=int, default=0, metavar="N",
                     help="images rectified in parallel [0: one per core; capped at the cores]")
    out.add_argument("--memory-gb", type=float, default=0.0, metavar="GB",
                     help="memory the views may use; a larger view is refused with its "
                     "estimate [0: half of what is available]")


def _rotation(args):
    from pipeline.use.views import view_rotation

    if args.rotation_gon is not None:
        return rotation_matrix(gon_to_rad(args.rotation_gon))
    return view_rotation(*args.direction, args.roll)


def axis_px_per_rad(camera):
    """Pixels per radian on the optical axis: c / p for every model (docs/conventions.md)."""
    return camera.params[0] / camera.pixel_size_mm


def build_view(args, camera):
    """The view the options describe; defaults keep the fisheye's resolution on its axis."""
    from pipeline.use.views import PanoramaView, PerspectiveView

    rotation = _rotation(args)
    scale = axis_px_per_rad(camera)
    if args.view == "perspective":
        if not 0.0 < args.fov < 180.0:
            raise InputError(f"--fov {args.fov}: a perspective view needs 0 < fov < 180 deg")
        if args.size:
            width, height = args.size
        else:
            width = height = int(round(2.0 * scale * np.tan(np.radians(args.fov) / 2.0)))
        _check_size(width, height, args.memory_gb)
        return PerspectiveView(width, height, args.fov, rotation)
    az = tuple(args.azimuth_range)
    el = tuple(args.elevation_range or DEFAULT_ELEVATION[args.view])
    if not (az[0] < az[1] and az[1] - az[0] <= 360.0):
        raise InputError(f"--azimuth-range {az[0]} {az[1]}: need FROM < TO within one turn")
    limit = 90.0 if args.view == "equirectangular" else 89.0
    if not (-limit <= el[0] < el[1] <= limit):
        raise InputError(f"--elevation-range {el[0]} {el[1]}: need FROM < TO within "
                         f"+/-{limit:g} deg for a {args.view} panorama")
    if args.size:
        width, height = args.size
    else:
        ppd = args.px_per_deg or scale * np.pi / 180.0
        if ppd <= 0:
            raise InputError(f"--px-per-deg {ppd}: must be positive")
        width = int(round((az[1] - az[0]) * ppd))
        span = (np.radians(el[1] - el[0]) if args.view == "equirectangular"
                else np.tan(np.radians(el[1])) - np.tan(np.radians(el[0])))
        height = int(round(span * ppd * 180.0 / np.pi))
    _check_size(width, height, args.memory_gb)
    return PanoramaView(args.view, width, height, az, el, rotation)


def _check_size(width, height, memory_gb=0.0):
    if not (0 < width <= 30000 and 0 < height <= 30000):
        raise InputError(f"output size {width} x {height} px: give --size W H between 1 and 30000")
    check_view(width, height, memory_gb)  # before any table is built


def main(args):
    # The stages import OpenCV: only when this command runs, not for every parser.
    from pipeline.use.camera_file import load_cameras
    from pipeline.use.rectify import find_images, rectify_files, sidecar_writer

    cameras = load_cameras(args.results)
    view = build_view(args, cameras.common)
    files = find_images(args.inputs)
    out_dir = Path(args.out) if args.out else Path(args.results).parent / "rectified"
    if args.jobs < 0:
        raise InputError(f"--jobs {args.jobs}: give 0 (one per core) or more")
    results = rectify_files(cameras, view, files, out_dir, args.interpolation, args.transparent,
                            args.jobs, sidecar_writer(view, cameras, args.results))
    failed = [r for r in results if r.error]
    for r in failed:
        print(f"fisheye rectify: skipped {r.source}: {r.error}", file=sys.stderr)
    print(f"{len(results) - len(failed)} of {len(results)} image(s) -> {out_dir} "
          f"({view.kind}, {view.width_px} x {view.height_px} px)")
    if failed:
        raise InputError(f"{len(failed)} of {len(results)} image(s) failed, first "
                         f"{failed[0].source}: {failed[0].error}")
    return 0
