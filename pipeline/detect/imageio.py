"""Images -> the linear green channel on the full pixel grid of docs/conventions.md, Frames.

- 8-bit PNG/TIFF/JPEG are sRGB-encoded (docs/conventions.md): decoded through the sRGB curve.
- 16-bit PNG/TIFF are linear: scaled to [0, 1].
- Camera RAW (NEF, CR2, ARW, DNG, ...) through rawpy: the Bayer mosaic itself, black level
  removed, scaled by the white level. Only the green photosites are measurements; `valid`
  marks them so the centre fit uses them alone (no demosaicing enters the geometry). The other
  sites hold the mean of their green neighbours, only for finding candidates and for ArUco.

Every image is read as stored, in the sensor's pixel frame where the calibration lives: an EXIF
orientation tag (cameras tag images shot upright) is ignored (`READ_AS_STORED`), and the RAW
mosaic is never flipped. Report overlays and `fisheye rectify` read the same way.
"""

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pipeline.errors import InputError
from pipeline.io import RAW_SUFFIXES

# cv2.imread flag to OR in everywhere: without it OpenCV rotates images by their EXIF tag.
READ_AS_STORED = cv2.IMREAD_IGNORE_ORIENTATION


@dataclass(frozen=True)
class GreenImage:
    """Linear green intensities (H, W) float32 in [0, 1]; `valid` marks measured samples
    (None: all); `encoding` is 'srgb8', 'linear16', 'linear' or 'raw'."""

    data: np.ndarray
    valid: np.ndarray | None = None
    encoding: str = "linear"
    meta: dict = field(default_factory=dict)
    srgb8: np.ndarray | None = field(default=None, repr=False)  # the 8-bit file data, if any

    def encoded8(self):
        """8-bit sRGB-encoded image (ArUco, overlays): the file's own bytes when it had them."""
        return self.srgb8 if self.srgb8 is not None else linear_to_srgb8(self.data)

    @property
    def shape(self):
        return self.data.shape


def srgb_to_linear(encoded):
    """sRGB decoding of values in [0, 1]."""
    e = np.asarray(encoded, dtype=np.float32)
    return np.where(e <= 0.04045, e / 12.92, ((e + 0.055) / 1.055) ** 2.4).astype(np.float32)


_SRGB_LUT = srgb_to_linear(np.arange(256) / 255.0)


def linear_to_srgb8(linear):
    """8-bit sRGB encoding of linear values (for ArUco and overlays), by a 4096-entry table."""
    x = np.clip(np.asarray(linear, dtype=np.float32), 0.0, 1.0)
    return _ENCODE_LUT[(x * 4095.0 + 0.5).astype(np.uint16)]


_LUT_IN = np.linspace(0.0, 1.0, 4096)
_ENCODE_LUT = np.rint(255.0 * np.where(_LUT_IN <= 0.0031308, 12.92 * _LUT_IN,
                                       1.055 * _LUT_IN ** (1 / 2.4) - 0.055)).astype(np.uint8)


def from_array(array):
    """A GreenImage from an in-memory array: uint8 (sRGB), uint16 (linear) or float (linear);
    colour arrays are BGR (OpenCV order) and give their green channel."""
    a = np.asarray(array)
    if a.ndim == 3:
        a = a[..., 1]
    if a.dtype == np.uint8:
        return GreenImage(_SRGB_LUT[a], None, "srgb8", srgb8=a)
    if a.dtype == np.uint16:
        return GreenImage((a.astype(np.float32) / 65535.0), None, "linear16")
    if np.issubdtype(a.dtype, np.floating):
        return GreenImage(a.astype(np.float32), None, "linear")
    raise InputError(f"unsupported image type {a.dtype}; use 8-bit, 16-bit or float images")


def read_green(path):
    """Read an image file as a GreenImage; unreadable files raise InputError."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: image not found")
    if path.suffix.lower() in RAW_SUFFIXES:
        return _read_raw(path)
    a = cv2.imread(str(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR | READ_AS_STORED)
    if a is None:
        raise InputError(f"{path}: cannot decode the image; use PNG, TIFF, JPEG or camera RAW")
    image = from_array(a)
    return GreenImage(image.data, None, image.encoding, {"path": str(path)}, image.srgb8)


def _read_raw(path):
    import rawpy

    try:
        with rawpy.imread(str(path)) as raw:
            mosaic = raw.raw_image_visible.astype(np.float32)
            colors = raw.raw_colors_visible.copy()
            desc = raw.color_desc.decode("ascii", "replace")
            black = np.asarray(raw.black_level_per_channel, dtype=np.float32)
            white = float(raw.white_level)
    except (rawpy.LibRawError, OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the RAW file ({exc})") from exc
    green_idx = [i for i, ch in enumerate(desc) if ch == "G"]
    if not green_idx or mosaic.ndim != 2:
        raise InputError(f"{path}: not a Bayer RAW file with green photosites ({desc!r})")
    data = (mosaic - black[colors]) / np.maximum(white - black[colors], 1.0)
    valid = np.isin(colors, green_idx)
    return GreenImage(fill_mosaic(np.clip(data, 0.0, None), valid), valid, "raw",
                      {"path": str(path), "cfa": desc})


def fill_mosaic(data, valid):
    """Non-green sites <- mean of their valid 4-neighbours (candidates and ArUco only)."""
    vals = np.where(valid, data, 0.0).astype(np.float32)
    kernel = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], np.float32)
    num = cv2.filter2D(vals, -1, kernel, borderType=cv2.BORDER_REFLECT)
    den = cv2.filter2D(valid.astype(np.float32), -1, kernel, borderType=cv2.BORDER_REFLECT)
    return np.where(valid, data, num / np.maximum(den, 1.0)).astype(np.float32)
