"""Image input: sRGB 8-bit is linearised, 16-bit is linear, RAW gives green photosites."""

import cv2
import numpy as np
import pytest

from pipeline.detect.imageio import from_array, linear_to_srgb8, read_green, srgb_to_linear
from pipeline.errors import InputError
from tests.detect.disc_render import write_dng


def test_srgb_round_trip_and_known_values():
    assert srgb_to_linear(np.array([0.0, 1.0])) == pytest.approx([0.0, 1.0])
    # sRGB 188/255 is linear ~0.5 (the curve, not a 2.2 power law, near the bottom).
    assert srgb_to_linear(188 / 255) == pytest.approx(0.5029, abs=1e-3)
    assert srgb_to_linear(10 / 255) == pytest.approx(10 / 255 / 12.92, rel=1e-6)
    x = np.linspace(0, 1, 101)
    assert srgb_to_linear(linear_to_srgb8(x) / 255.0) == pytest.approx(x, abs=0.01)


def test_png_8_and_16_bit_and_colour(tmp_path):
    grey8 = np.full((4, 5), 188, np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), grey8)
    assert read_green(tmp_path / "a.png").data == pytest.approx(0.5029, abs=1e-3)
    grey16 = np.full((4, 5), 32768, np.uint16)
    cv2.imwrite(str(tmp_path / "b.tif"), grey16)
    img = read_green(tmp_path / "b.tif")
    assert img.encoding == "linear16" and img.data == pytest.approx(0.5, abs=1e-4)
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 1] = 255
    assert from_array(bgr).data == pytest.approx(1.0)


def test_raw_dng_uses_green_photosites(tmp_path):
    h, w = 32, 48
    rng = np.random.default_rng(0)
    mosaic = rng.integers(64, 4095, (h, w)).astype(np.uint16)
    write_dng(tmp_path / "m.dng", mosaic)
    img = read_green(tmp_path / "m.dng")
    assert img.encoding == "raw" and img.shape == (h, w)
    green = np.zeros((h, w), bool)
    green[0::2, 1::2] = True   # RGGB: G at (even row, odd col) and (odd row, even col)
    green[1::2, 0::2] = True
    assert np.array_equal(img.valid, green)
    expect = (mosaic.astype(float) - 64) / (4095 - 64)
    assert img.data[green] == pytest.approx(expect[green], abs=1e-6)


def test_unreadable_image_is_input_error(tmp_path):
    (tmp_path / "x.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="cannot decode"):
        read_green(tmp_path / "x.png")
    with pytest.raises(InputError, match="not found"):
        read_green(tmp_path / "missing.jpg")


def _jpeg_with_orientation(gray8, orientation):
    """JPEG bytes with an EXIF APP1 segment holding only the orientation tag (0x0112)."""
    ok, buf = cv2.imencode(".jpg", gray8, [cv2.IMWRITE_JPEG_QUALITY, 95])
    tiff = (b"II*\x00" + (8).to_bytes(4, "little") + (1).to_bytes(2, "little")
            + (0x0112).to_bytes(2, "little") + (3).to_bytes(2, "little")
            + (1).to_bytes(4, "little") + orientation.to_bytes(2, "little") + b"\x00\x00"
            + (0).to_bytes(4, "little"))
    payload = b"Exif\x00\x00" + tiff
    app1 = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    data = buf.tobytes()
    return data[:2] + app1 + data[2:]


def test_exif_orientation_is_ignored(tmp_path):
    """A camera tags an upright shot with orientation 6 (rotate 90 degrees): calibration
    lives in the sensor's pixel frame, so the image is read as stored."""
    gray = np.zeros((30, 50), np.uint8)
    gray[5:10, 30:45] = 255
    path = tmp_path / "tagged.jpg"
    path.write_bytes(_jpeg_with_orientation(gray, 6))
    assert cv2.imread(str(path), cv2.IMREAD_GRAYSCALE).shape == (50, 30)  # OpenCV rotates
    img = read_green(path)
    assert img.shape == (30, 50)
    assert img.data[7, 37] > 0.8 and img.data[20, 10] < 0.05
