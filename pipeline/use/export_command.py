"""`fisheye export RESULTS.json --to FORMAT --out PATH`: the calibration for other software.

opencv-fisheye: cv2.FileStorage YAML (SPEC section 4: image_width, image_height, K, D (4x1),
fov_deg, fit_rms_px, fit_max_px); opencv: the same with the rational model, D (8x1) in
cv2.projectPoints order (k1, k2, p1, p2, k3, k4, k5, k6); colmap: cameras.txt with
OPENCV_FISHEYE cameras (FULL_OPENCV where only the rational model holds); json: our
camera file, loaded again by `fisheye rectify`.
"""

from pathlib import Path

import cv2

from pipeline.errors import InputError
from pipeline.io import atomic_write, check_output_file
from pipeline.use.camera_file import load_cameras, write_camera_file
from pipeline.use.export import (
    OPENCV_LIMIT_DEG,
    ExportRefused,
    export_fit,
    observed_field_deg,
    sensor_field_deg,
)
from pipeline.workflow.outputs import register_export

OPENCV_MODEL = {"opencv-fisheye": "opencv-fisheye", "opencv": "opencv-rational"}


def write_opencv_yaml(path, fit, source=""):
    """cv2.FileStorage YAML of a fit; extra keys: model, max_incidence_deg, n_rays, source.

    FileStorage formats in memory and our atomic write puts it on disk, so a folder that
    cannot be written is a clear OSError of ours, never an OpenCV emitter error."""
    # The name only tells FileStorage the format (YAML); nothing is written under it.
    storage = cv2.FileStorage("calibration.yaml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    storage.write("model", fit.model)
    storage.write("image_width", fit.width_px)
    storage.write("image_height", fit.height_px)
    storage.write("K", fit.K)
    storage.write("D", fit.D.reshape(-1, 1))
    storage.write("fov_deg", fit.fov_deg)
    storage.write("max_incidence_deg", fit.max_incidence_deg)
    storage.write("fit_rms_px", fit.fit_rms_px)
    storage.write("fit_max_px", fit.fit_max_px)
    storage.write("n_rays", fit.n_rays)
    if source:
        storage.write("source", source)
    text = storage.releaseAndGetString()
    atomic_write(path, lambda handle: handle.write(text))


COLMAP_MODEL = {"opencv-fisheye": "OPENCV_FISHEYE", "opencv-rational": "FULL_OPENCV"}


def colmap_line(camera_id, fit):
    """One cameras.txt line, fx fy cx cy then D in OpenCV's order (COLMAP's too), with the
    principal point moved by +0.5 px to COLMAP's pixel origin."""
    k = fit.K
    params = [k[0, 0], k[1, 1], k[0, 2] + 0.5, k[1, 2] + 0.5, *fit.D]
    return f"{camera_id} {COLMAP_MODEL[fit.model]} {fit.width_px} {fit.height_px} " + \
        " ".join(f"{p:.12g}" for p in params)


def colmap_fit(camera, field_deg, tolerance_px):
    """OPENCV_FISHEYE, or FULL_OPENCV (rational) where only that one holds in tolerance."""
    try:
        return export_fit(camera, "opencv-fisheye", field_deg, tolerance_px)
    except ExportRefused as refused:
        if field_deg >= OPENCV_LIMIT_DEG:
            raise
        try:
            return export_fit(camera, "opencv-rational", field_deg, tolerance_px)
        except ExportRefused:
            raise refused from None


def write_colmap(path, fits, source=""):
    """cameras.txt; fits: [(label, fit)], camera ids 1.. in that order."""
    def body(handle):
        handle.write("# Camera list with one line of data per camera:\n"
                     "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                     f"# Number of cameras: {len(fits)}\n")
        if source:
            handle.write(f"# Fitted to {source} by `fisheye export --to colmap`\n")
        for i, (label, fit) in enumerate(fits, start=1):
            handle.write(f"# camera {i}: {label}; fit rms {fit.fit_rms_px:.4f} px, max "
                         f"{fit.fit_max_px:.4f} px up to {fit.max_incidence_deg:.2f} deg\n")
            handle.write(colmap_line(i, fit) + "\n")
    atomic_write(path, body)


def fitted_field_deg(args, cameras):
    """--max-incidence-deg, else results' max_incidence_deg, else the field of the adjusted
    points seen in the images, else the whole sensor's."""
    if args.max_incidence_deg is not None:
        if not 0.0 < args.max_incidence_deg < 180.0:
            raise InputError(f"--max-incidence-deg {args.max_incidence_deg}: give 0 < deg < 180")
        return args.max_incidence_deg
    if cameras.max_incidence_deg is not None:
        return cameras.max_incidence_deg
    observed = observed_field_deg(cameras)
    return observed if observed is not None else sensor_field_deg(cameras.common)


def _report(fit, path):
    print(f"{path}: {fit.model} fit rms {fit.fit_rms_px:.4f} px, max {fit.fit_max_px:.4f} px "
          f"over {fit.max_incidence_deg:.2f} deg incidence (fov {fit.fov_deg:.2f} deg)")


def main(args):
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
    field = fitted_field_deg(args, cameras)
    if args.format == "colmap":
        labels = [("common interior orientation", cameras.common)] + \
            [(f"image {name}", cam) for name, cam in sorted(cameras.per_image.items())]
        fits = [(label, colmap_fit(cam, field, args.tolerance_px)) for label, cam in labels]
        write_colmap(out, fits, str(args.results))
        for _, fit in fits:
            _report(fit, out)
        return 0
    fit = export_fit(cameras.common, OPENCV_MODEL[args.format], field, args.tolerance_px)
    write_opencv_yaml(out, fit, str(args.results))
    _report(fit, out)
    if cameras.per_image:
        print(f"note: {len(cameras.per_image)} image(s) have their own interior orientation; "
              "this file holds the common one (--to colmap or json keep them all)")
    return 0


