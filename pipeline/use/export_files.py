"""Export files: cv2.FileStorage YAML of a fit and COLMAP cameras.txt (docs/using.md)."""


import cv2

from pipeline.errors import InputError
from pipeline.io import atomic_write
from pipeline.use.export import (
    OPENCV_LIMIT_DEG,
    ExportRefused,
    export_fit,
    observed_field_deg,
    sensor_field_deg,
)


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


def fitted_field_deg(max_incidence_deg, cameras):
    """`max_incidence_deg` if given, else the results' max_incidence_deg, else the field of
    the adjusted points seen in the images, else the whole sensor's."""
    if max_incidence_deg is not None:
        if not 0.0 < max_incidence_deg < 180.0:
            raise InputError(f"--max-incidence-deg {max_incidence_deg}: give 0 < deg < 180")
        return max_incidence_deg
    if cameras.max_incidence_deg is not None:
        return cameras.max_incidence_deg
    observed = observed_field_deg(cameras)
    return observed if observed is not None else sensor_field_deg(cameras.common)
