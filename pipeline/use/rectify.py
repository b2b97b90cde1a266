"""Rectified views of fisheye images: remap tables from the forward model, applied in batch.

For each output pixel the view gives a ray; projecting that ray with the calibrated model
(pipeline.camera, exact, no iteration) gives the source pixel. The tables are built once per
distinct camera and applied with cv2.remap. Output pixels whose ray the model cannot image, or
that fall off the sensor, get no source: black, or transparent with --transparent.
"""

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pipeline.atomic import remove_stale_temps, temp_prefix
from pipeline.camera import Camera, angles_from_matrix, rotation_matrix
from pipeline.detect.imageio import READ_AS_STORED
from pipeline.errors import InputError
from pipeline.io import RASTER_SUFFIXES, write_json
from pipeline.parallel import worker_count
from pipeline.use.camera_file import CameraSet, camera_file_dict

INTERPOLATIONS = {"linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC,
                  "lanczos": cv2.INTER_LANCZOS4}
_NO_SOURCE = -1.0e4  # far outside any image, so BORDER_CONSTANT fills it


@dataclass(frozen=True)
class RemapTables:
    """cv2.remap tables (float32, H x W) and the mask of output pixels with a source."""

    map_x: np.ndarray
    map_y: np.ndarray
    valid: np.ndarray


def remap_tables(camera, view, pixels_per_chunk=65536):
    """Source pixel of every output pixel of `view`, through the forward model of `camera`.

    Computed in bands of rows whose temporaries fit the CPU caches: three times faster than
    one pass, and a 6000 x 1500 panorama would otherwise hold GB of float64 intermediates.
    """
    shape = (view.height_px, view.width_px)
    map_x, map_y = np.empty(shape, np.float32), np.empty(shape, np.float32)
    valid = np.empty(shape, bool)
    u = np.arange(view.width_px, dtype=float)
    rows_per_chunk = max(1, pixels_per_chunk // view.width_px)
    for top in range(0, view.height_px, rows_per_chunk):
        v = np.arange(top, min(top + rows_per_chunk, view.height_px), dtype=float)
        grid = np.stack(np.meshgrid(u, v), axis=-1)
        uv, ok = camera.project_px(view.rays(grid))
        band = slice(top, top + len(v))
        map_x[band] = np.where(ok, uv[..., 0], _NO_SOURCE)
        map_y[band] = np.where(ok, uv[..., 1], _NO_SOURCE)
        valid[band] = ok
    return RemapTables(map_x, map_y, valid)


def _full_scale(dtype):
    return np.iinfo(dtype).max if np.issubdtype(dtype, np.integer) else 1.0


def apply_tables(image, tables, interpolation="linear", transparent=False):
    """The rectified image; with `transparent` an alpha channel marks pixels with a source."""
    flag = INTERPOLATIONS[interpolation]
    out = cv2.remap(image, tables.map_x, tables.map_y, flag, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0)
    if not transparent:
        return out
    # The alpha channel is the remapped coverage of the sensor, so it fades over the last
    # half pixel exactly as the image does.
    ones = np.full(image.shape[:2], _full_scale(image.dtype), image.dtype)
    alpha = cv2.remap(ones, tables.map_x, tables.map_y, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if out.ndim == 2:
        out = cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)
    elif out.shape[2] == 4:
        out = out[..., :3]
    return np.dstack([out, alpha])


def exterior_of_view(exterior, rotation):
    """(6,) X0, Y0, Z0 [m], omega, phi, kappa [rad] of a view of an image whose exterior
    orientation is `exterior` (same form): same centre, rotation R_image @ R_camera_from_view."""
    r_view = rotation_matrix(exterior[3:6]) @ rotation
    return np.r_[exterior[:3], angles_from_matrix(r_view)]


def view_camera(view, pixel_size_mm):
    """The perspective view as a Camera of our models (c = focal length), for camera files."""
    c_mm = view.focal_px * pixel_size_mm
    return Camera.from_parameters("perspective", view.width_px, view.height_px, pixel_size_mm,
                                  {"c": c_mm})


def find_images(inputs):
    """Image files named directly or found (non-recursively) in the given folders."""
    files = []
    for item in map(Path, inputs):
        if item.is_dir():
            files += sorted(p for p in item.iterdir() if p.suffix.lower() in RASTER_SUFFIXES)
        elif item.is_file():
            files.append(item)
        else:
            raise InputError(f"{item}: no such image or folder")
    if not files:
        raise InputError(f"no images ({', '.join(RASTER_SUFFIXES)}) in "
                         f"{', '.join(map(str, inputs))}")
    stems = [p.stem for p in files]
    duplicate = next((s for s in stems if stems.count(s) > 1), None)
    if duplicate:
        raise InputError(f"two input images are called {duplicate!r}; outputs would collide, "
                         "rectify the folders separately")
    return files


def output_path(out_dir, source, view_kind, transparent):
    suffix = source.suffix.lower()
    if transparent and suffix not in (".png", ".tif", ".tiff"):
        suffix = ".png"  # JPEG has no alpha channel
    return Path(out_dir) / f"{source.stem}_{view_kind}{suffix}"


@dataclass(frozen=True)
class RectifyResult:
    """One image's outcome: the written file, or the reason it failed."""

    source: Path
    output: Path | None
    error: str = ""


class _TableCache:
    """Tables of the common camera, built once; an image with its own interior orientation
    (results.json per_image) gets its own tables, not kept, so memory stays bounded."""

    def __init__(self, view, common):
        self.view, self.common = view, common
        self.common_tables = remap_tables(common, view)

    def get(self, camera):
        if camera is self.common:
            return self.common_tables
        return remap_tables(camera, self.view)


def _rectify_one(source, cameras, cache, view, out_dir, interpolation, transparent, sidecar):
    # As stored, in the sensor frame the camera was calibrated in (UNCHANGED already ignores
    # the EXIF orientation; READ_AS_STORED says so).
    image = cv2.imread(str(source), cv2.IMREAD_UNCHANGED | READ_AS_STORED)
    if image is None:
        return RectifyResult(source, None, "not a readable image")
    camera = cameras.for_image(source.stem)
    if image.shape[:2] != (camera.height_px, camera.width_px):
        return RectifyResult(source, None, f"{image.shape[1]} x {image.shape[0]} px, but the "
                             f"camera is {camera.width_px} x {camera.height_px} px; rectify "
                             "full-resolution images of the calibrated camera")
    out = apply_tables(image, cache.get(camera), interpolation, transparent)
    target = output_path(out_dir, source, view.kind, transparent)
    # Named after this process, so a rerun removes it if we are killed; cv2 needs the suffix.
    partial = target.with_name(f"{temp_prefix(target)}{threading.get_ident()}{target.suffix}")
    if not cv2.imwrite(str(partial), out):
        partial.unlink(missing_ok=True)
        return RectifyResult(source, None, f"cannot write {target}")
    os.replace(partial, target)  # no half-written image under the final name
    sidecar(source.stem, camera, target.with_suffix(".json"))
    return RectifyResult(source, target)


def rectify_files(cameras, view, files, out_dir, interpolation="linear", transparent=False,
                  jobs=0, sidecar=None):
    """Rectify every file; returns a RectifyResult per file (failures carry their reason).

    The common tables are built before the workers start; cv2 releases the GIL in imread,
    remap and imwrite, so threads run the images in parallel.
    """
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    remove_stale_temps(out_dir)  # of a rectify that was killed
    cache = _TableCache(view, cameras.common)
    sidecar = sidecar or (lambda *args: None)
    workers = worker_count(jobs, len(files))  # jobs: 1000 is not 1000 threads
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda f: _rectify_one(f, cameras, cache, view, out_dir,
                                                    interpolation, transparent, sidecar), files))


def sidecar_writer(view, cameras, results_path):
    """A function writing the view description beside each output image.

    For a perspective view it is also a camera file of the virtual pinhole (model
    perspective, c = focal length), with the view's exterior orientation under "images"
    when the calibration knows the image's.
    """
    def write(stem, camera, path):
        data = {"view": view.kind, "source_image": stem, "calibration": str(results_path),
                "width_px": view.width_px, "height_px": view.height_px,
                "R_camera_from_view": view.rotation.tolist(), **view.describe()}
        exterior = cameras.exterior.get(stem)
        poses = {} if exterior is None else {stem: exterior_of_view(exterior, view.rotation)}
        if view.kind == "perspective":
            virtual = view_camera(view, camera.pixel_size_mm)
            data.update(camera_file_dict(CameraSet(virtual, exterior=poses)))
        elif poses:
            data["images"] = camera_file_dict(CameraSet(camera, exterior=poses))["images"]
        write_json(path, data)
    return write
