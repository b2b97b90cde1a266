"""`fisheye export RESULTS.json --to FORMAT --out PATH`: the calibration for other software.

opencv-fisheye: cv2.FileStorage YAML (docs/conventions.md: image_width, image_height, K, D (4x1),
fov_deg, fit_rms_px, fit_max_px); opencv: the same with the rational model, D (8x1) in
cv2.projectPoints order (k1, k2, p1, p2, k3, k4, k5, k6); colmap: cameras.txt with
OPENCV_FISHEYE cameras (FULL_OPENCV where only the rational model holds); json: our
camera file, loaded again by `fisheye rectify`; ds, eucm: a Kalibr camchain YAML of the
double sphere or EUCM fit (pipeline/use/unified.py, valid past 180 degrees).
"""

from pathlib import Path

from pipeline.atomic import check_output_file
from pipeline.errors import InputError
from pipeline.workflow.outputs import register_export

OPENCV_MODEL = {"opencv-fisheye": "opencv-fisheye", "opencv": "opencv-rational"}
UNIFIED = ("ds", "eucm")  # Kalibr camchain YAML of a double sphere / EUCM fit


def add_arguments(parser):
    parser.add_argument("results", metavar="RESULTS.json")
    parser.add_argument("--to", required=True, dest="format",
                        choices=("opencv-fisheye", "opencv", "colmap", "json", *UNIFIED))
    parser.add_argument("--out", required=True, metavar="PATH")
    parser.add_argument("--max-incidence-deg", type=float, metavar="DEG",
                        help="fit over rays up to this incidence angle [the calibrated field: "
                             "results max_incidence_deg, else the sensor's]")
    parser.add_argument("--tolerance-px", type=float, default=1.0, metavar="PX",
                        help="refuse a fit whose largest error exceeds this [1.0]")


def _report(fit, path):
    print(f"{path}: {fit.model} fit rms {fit.fit_rms_px:.4f} px, max {fit.fit_max_px:.4f} px "
          f"over {fit.max_incidence_deg:.2f} deg incidence (fov {fit.fov_deg:.2f} deg)")


def _colmap(args, cameras, field, out):
    """cameras.txt: the common camera, then each image's own interior orientation."""
    from pipeline.use.export_files import colmap_fit, write_colmap

    labels = [("common interior orientation", cameras.common)] + \
        [(f"image {name}", cam) for name, cam in sorted(cameras.per_image.items())]
    fits = [(label, colmap_fit(cam, field, args.tolerance_px)) for label, cam in labels]
    write_colmap(out, fits, str(args.results))
    for _, fit in fits:
        _report(fit, out)
    return 0


def _unified(args, cameras, field, out):
    """Kalibr camchain of the double sphere or EUCM fit (docs/using.md)."""
    from pipeline.use.kalibr import write_camchain
    from pipeline.use.unified import export_unified

    fit = export_unified(cameras.common, args.format, field, args.tolerance_px)
    write_camchain(out, fit, str(args.results))
    print(f"{out}: Kalibr camchain, {fit.model} fit rms {fit.fit_rms_px:.4f} px, max "
          f"{fit.fit_max_px:.4f} px over {fit.max_incidence_deg:.2f} deg incidence "
          f"(fov {2 * fit.max_incidence_deg:.2f} deg)")
    return 0


def main(args):
    # The stages import scipy and OpenCV: only when this command runs, not for every parser.
    from pipeline.use.camera_file import load_cameras, write_camera_file
    from pipeline.use.export import export_fit
    from pipeline.use.export_files import fitted_field_deg, write_opencv_yaml

    cameras = load_cameras(args.results)
    out = Path(args.out)
    if args.format == "colmap" and out.is_dir():
        out = out / "cameras.txt"
    check_output_file(out, inputs=(args.results,))  # before any fitting work
    if args.tolerance_px <= 0:
        raise InputError(f"--tolerance-px {args.tolerance_px}: must be positive")
    register_export(args.results, out)  # a rerun of the run removes it with the rest
    if args.format == "json":
        write_camera_file(out, cameras, source=str(args.results))
        print(f"{out}: camera file ({cameras.common.model}, {len(cameras.per_image)} "
              "per-image parameter set(s))")
        return 0
    field = fitted_field_deg(args.max_incidence_deg, cameras)
    if args.format in UNIFIED:
        return _unified(args, cameras, field, out)
    if args.format == "colmap":
        return _colmap(args, cameras, field, out)
    fit = export_fit(cameras.common, OPENCV_MODEL[args.format], field, args.tolerance_px)
    write_opencv_yaml(out, fit, str(args.results))
    _report(fit, out)
    if cameras.per_image:
        print(f"note: {len(cameras.per_image)} image(s) have their own interior orientation; "
              "this file holds the common one (--to colmap or json keep them all)")
    return 0


