"""Analytic renders of targets (docs/conventions.md) under a known homography, for detector tests.

The target's local frame is in units of d (disc radius 0.5, black square half-side 1, marker
centre at (0, -4.5), side 5); a 3x3 homography H maps local (u, v up, 1) to pixels (u, v down).
Each pixel is the mean of k x k sub-samples (pixel integration), then a Gaussian blur (optics),
noise, and optional sRGB encoding to 8 bit. The true centre is H (0, 0).
"""

import cv2
import numpy as np
import tifffile

WHITE, BLACK, WALL = 0.9, 0.05, 0.5


def homography(centre_px, diameter_px, tilt_deg=0.0, tilt_axis_deg=0.0, rotation_deg=0.0,
               perspective=0.0):
    """H for a disc of `diameter_px` at `centre_px`, foreshortened by cos(tilt) across the
    tilt axis, rotated in the image, plus a projective term `perspective` (1/d units)."""
    s = diameter_px  # px per d
    a = np.deg2rad(tilt_axis_deg)
    rot_axis = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    squash = rot_axis @ np.diag([1.0, np.cos(np.deg2rad(tilt_deg))]) @ rot_axis.T
    r = np.deg2rad(rotation_deg)
    rot = np.array([[np.cos(r), -np.sin(r)], [np.sin(r), np.cos(r)]])
    flip = np.diag([1.0, -1.0])  # local v up -> pixel v down
    lin = s * squash @ rot @ flip
    h = np.eye(3)
    h[:2, :2] = lin
    h[:2, 2] = centre_px
    proj = np.eye(3)
    proj[2, :2] = [perspective * np.cos(a), perspective * np.sin(a)]
    return h @ proj


def project(h, pts):
    p = np.c_[pts, np.ones(len(pts))] @ h.T
    return p[:, :2] / p[:, 2:]


def _marker_bits(marker_id, dictionary="DICT_4X4_250"):
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    img = cv2.aruco.generateImageMarker(d, marker_id, 6)
    return img > 127  # (6, 6) incl. the black border


def reflectance(local, polarity="bright", marker_id=None, background=WALL):
    """Reflectance at local points (N, 2) in units of d."""
    u, v = local[:, 0], local[:, 1]
    if polarity == "dark":
        out = np.full(len(local), WHITE)
        out[u * u + v * v < 0.25] = BLACK
        return out
    out = np.full(len(local), background)
    square = (np.abs(u) < 1.0) & (np.abs(v) < 1.0)
    out[square] = BLACK
    out[u * u + v * v < 0.25] = WHITE
    if marker_id is not None:
        paper = (np.abs(u) < 3.5) & (v < 2.0) & (v > -8.0) & ~square
        out[paper] = WHITE
        bits = _marker_bits(marker_id)
        col = np.floor((u + 2.5) / (5.0 / 6.0)).astype(int)
        row = np.floor((-2.0 - v) / (5.0 / 6.0)).astype(int)
        inside = (col >= 0) & (col < 6) & (row >= 0) & (row < 6)
        out[inside] = np.where(bits[row[inside], col[inside]], WHITE, BLACK)
    return out


def _extent(marker_id):
    if marker_id is None:
        return np.array([[-1.5, -1.5], [1.5, -1.5], [1.5, 1.5], [-1.5, 1.5]])
    return np.array([[-4.0, -8.5], [4.0, -8.5], [4.0, 2.5], [-4.0, 2.5]])


def render(size_hw, targets, *, supersample=6, blur_px=0.6, noise=0.005, srgb=True, rng=None,
           polarity="bright", light_gradient=(0.0, 0.0)):
    """Image (uint8 sRGB or float linear) of targets [(H, marker_id or None), ...]; each
    pixel is the mean of supersample^2 point samples."""
    h, w = size_hw
    k = supersample
    sub = (np.arange(k) + 0.5) / k - 0.5
    base = WHITE if polarity == "dark" else WALL
    img = np.full((h, w), base)
    for hom, marker_id in targets:
        box = project(hom, _extent(marker_id))
        x0, y0 = np.maximum(np.floor(box.min(0)).astype(int) - 1, 0)
        x1, y1 = np.minimum(np.ceil(box.max(0)).astype(int) + 2, [w, h])
        if x1 <= x0 or y1 <= y0:
            continue
        ys, xs = np.mgrid[y0:y1, x0:x1].astype(float)
        grid = (y1 - y0, x1 - x0, k, k)
        sx = np.broadcast_to(xs[..., None, None] + sub[None, None, None, :], grid).ravel()
        sy = np.broadcast_to(ys[..., None, None] + sub[None, None, :, None], grid).ravel()
        local = project(np.linalg.inv(hom), np.c_[sx, sy])
        refl = reflectance(local, polarity, marker_id, base)
        ext = _extent(marker_id)
        outside = ((local[:, 0] < ext[0, 0]) | (local[:, 0] > ext[1, 0])
                   | (local[:, 1] < ext[0, 1]) | (local[:, 1] > ext[2, 1]))
        patch = img[y0:y1, x0:x1].copy()
        refl = np.where(outside, np.repeat(patch.ravel(), k * k), refl)
        img[y0:y1, x0:x1] = refl.reshape(y1 - y0, x1 - x0, k * k).mean(-1)
    ys, xs = np.mgrid[0:h, 0:w].astype(float)
    gx, gy = light_gradient
    img *= 1.0 + gx * (xs / w - 0.5) + gy * (ys / h - 0.5)
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    rng = rng or np.random.default_rng(0)
    img = np.clip(img + rng.normal(0.0, noise, img.shape), 0.0, 1.0)
    if not srgb:
        return img.astype(np.float32)
    enc = np.where(img <= 0.0031308, 12.92 * img, 1.055 * img ** (1 / 2.4) - 0.055)
    return np.round(enc * 255).astype(np.uint8)


def write_dng(path, mosaic, black=64, white=4095):
    """A minimal DNG of a 2x2 RGGB Bayer mosaic (uint16) with the tags LibRaw needs."""
    tags = [(50706, "B", 4, (1, 4, 0, 0), True), (50707, "B", 4, (1, 1, 0, 0), True),
            (33421, "H", 2, (2, 2), True), (33422, "B", 4, (0, 1, 1, 2), True),
            (50717, "I", 1, white, True), (50714, "H", 1, black, True),
            (50708, "s", 0, "Test Cam", True), (271, "s", 0, "Test", True),
            (272, "s", 0, "Cam", True)]
    tifffile.imwrite(path, mosaic, photometric=32803, compression=None, subfiletype=0,
                     extratags=tags, metadata=None)
