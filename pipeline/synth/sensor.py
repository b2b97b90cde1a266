"""The sensor after the optics: blur, exposure, Poisson-Gaussian noise, quantisation, files.

Input is linear radiance (reflectance times vignetting) per RGB channel. Exposure maps white
(0.9) on the axis to `render.exposure` of full scale. Noise, when on, is Poisson shot noise on
the electrons plus Gaussian read noise (full_well_e, read_noise_e), drawn from the rng given,
so the same seed gives the same bytes. 8-bit output is sRGB-encoded, 16-bit stays linear
(docs/conventions.md, Targets).
"""

from pathlib import Path

import cv2
import numpy as np

from pipeline.errors import ConfigError, InputError
from pipeline.synth.texture import WHITE

POISSON_EXACT_E = 100.0
EXTENSIONS = {"png": ".png", "tiff": ".tif", "jpg": ".jpg"}


def srgb_encode(linear):
    x = np.clip(linear, 0.0, 1.0)
    high = np.asarray(1.055 * np.power(x, x.dtype.type(1 / 2.4)) - 0.055)
    low = x <= 0.0031308
    high[low] = 12.92 * x[low]
    return high


def srgb_decode(encoded):
    """Inverse of srgb_encode, for values in [0, 1] (e.g. uint8 / 255)."""
    y = np.asarray(encoded, float)
    return np.where(y <= 0.04045, y / 12.92, np.power((y + 0.055) / 1.055, 2.4))


def expose(radiance, render_cfg, rng):
    """Signal as a fraction of full scale, float32 (..., 3), blurred and (optionally) noisy."""
    signal = radiance.astype(np.float32) * np.float32(render_cfg.exposure / WHITE)
    if render_cfg.blur_sigma_px > 0:
        signal = cv2.GaussianBlur(signal, (0, 0), render_cfg.blur_sigma_px,
                                  borderType=cv2.BORDER_REFLECT)
    if render_cfg.noise:
        well, read = np.float32(render_cfg.full_well_e), np.float32(render_cfg.read_noise_e)
        electrons = np.maximum(signal, 0.0, out=signal)
        electrons *= well
        # Shot noise: exact Poisson below POISSON_EXACT_E electrons, its Gaussian limit above
        # (the Poisson-Gaussian model), both drawn here so the seed fixes every value.
        z = rng.standard_normal(signal.shape, dtype=np.float32)
        low = (electrons > 0) & (electrons < POISSON_EXACT_E)  # zero stays zero
        shot_low = rng.poisson(electrons[low]).astype(np.float32)
        spread = electrons + read * read
        np.sqrt(spread, out=spread)
        spread *= z
        electrons += spread  # in place: signal now holds the noisy electrons
        electrons[low] = shot_low + read * z[low]
        signal = electrons
        signal /= well
    return np.clip(signal, 0.0, 1.0, out=signal)


def quantise(signal, bit_depth):
    """uint8 sRGB or uint16 linear."""
    signal = np.asarray(signal, np.float32)
    if bit_depth == 8:
        return np.rint(srgb_encode(signal) * np.float32(255.0)).astype(np.uint8)
    return np.rint(signal * np.float32(65535.0)).astype(np.uint16)


def to_linear(image):
    """Linear intensity in [0, 1] of an image written by quantise (8-bit sRGB or 16-bit)."""
    if image.dtype == np.uint8:
        return srgb_decode(image / 255.0)
    return image / 65535.0


def image_path(folder, name, render_cfg):
    return Path(folder) / (name + EXTENSIONS[render_cfg.format])


def write_image(path, image, render_cfg):
    """Write RGB `image` deterministically (fixed encoder settings, no timestamps)."""
    fmt = render_cfg.format
    if fmt == "jpg" and image.dtype != np.uint8:
        raise ConfigError("render.format: jpg holds 8 bits only; use png or tiff for bit_depth 16")
    if fmt == "png":
        params = [cv2.IMWRITE_PNG_COMPRESSION, render_cfg.png_compression]
    elif fmt == "jpg":
        params = [cv2.IMWRITE_JPEG_QUALITY, render_cfg.jpeg_quality,
                  cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    else:
        params = [cv2.IMWRITE_TIFF_COMPRESSION, 5]  # LZW
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(image[..., ::-1]), params):
        raise InputError(f"{path}: cannot write the image (check the folder is writable)")
    return path
