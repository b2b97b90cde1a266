"""Disc candidates from local contrast: threshold against a local mean, connected components,
then cheap shape and surround tests; the survivors go to the subpixel fit (ellipse.py).

The threshold is a ratio to the local mean (a box mean over a window wider than the largest
target), so it follows uneven light: a bright disc is brighter than `ratio` times its
neighbourhood, a dark dot darker than its neighbourhood divided by `ratio`.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.detect.ellipse import disc_inside


@dataclass(frozen=True)
class Candidate:
    """A connected component: centroid (u, v) px, moment ellipse A (p^T A p = 1), area px."""

    centre: np.ndarray
    shape: np.ndarray
    area: int
    bbox: tuple  # x, y, w, h
    fill: float  # area over the area of its moment ellipse (1 for a filled ellipse)


@dataclass(frozen=True)
class Rejected:
    centre: np.ndarray
    reason: str
    diameter_px: float = float("nan")


def polarity_sign(polarity):
    """+1 for bright discs, -1 for dark dots: the sign of a target's contrast."""
    return 1.0 if polarity == "bright" else -1.0


def _small_mean(image, window_px):
    """Box mean over `window_px` at 1/4 scale (as good for a threshold and 16x cheaper)."""
    k = int(window_px) | 1
    small = cv2.resize(image, (max(image.shape[1] // 4, 1), max(image.shape[0] // 4, 1)),
                       interpolation=cv2.INTER_AREA)
    return cv2.blur(small, (max(k // 4, 3) | 1,) * 2, borderType=cv2.BORDER_REFLECT)


def binary(image, window_px, ratio, polarity, floor=0.01):
    """Target pixels (uint8 0/1) by a ratio test on the image itself: brighter than `ratio` x
    the local mean (bright discs), or darker than the local mean / `ratio` (dark dots), with
    a margin `floor` (linear units) against noise in the dark. Both tests are invariant to
    the illumination, which scales pixel and mean alike."""
    mean = _small_mean(image, window_px)
    bright = polarity == "bright"
    threshold = ratio * mean + floor if bright else mean / ratio - floor
    threshold = cv2.resize(threshold, (image.shape[1], image.shape[0]),
                           interpolation=cv2.INTER_LINEAR)
    return cv2.compare(image, threshold, cv2.CMP_GT if bright else cv2.CMP_LT) // 255


def components(mask, min_area, max_area, min_fill=0.35, lit=None):
    """Candidates from a binary mask, filtered by area and bounding-box fill; also rejections
    of components that are target-sized but the wrong shape. Components outside the
    LitRegion `lit` (sensor noise around a fisheye's image circle) are dropped unrecorded,
    before any per-component work."""
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    stats, cents = stats[1:], cents[1:]
    area = stats[:, cv2.CC_STAT_AREA]
    w, h = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    sized = (area >= min_area) & (area <= max_area)
    if lit is not None:
        sized[sized] = lit.distance_px(cents[sized]) > 0
    fill = area / np.maximum(w * h, 1)
    keep = sized & (fill >= min_fill)
    out, rejected = [], []
    for i in np.flatnonzero(sized & ~keep):
        rejected.append(Rejected(cents[i], "component not compact (fill of its box)"))
    for i in np.flatnonzero(keep):
        x, y, bw, bh = (int(v) for v in stats[i, :4])
        roi = (labels[y:y + bh, x:x + bw] == i + 1).astype(np.uint8)
        m = cv2.moments(roi, binaryImage=True)
        cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
        # A uniform ellipse with semi-axes a, b has second moments a^2/4, b^2/4.
        if np.linalg.det(cov) <= 1e-6:
            rejected.append(Rejected(cents[i], "degenerate component"))
            continue
        # Thresholding a blurred disc cuts it short by about half a pixel all round; without
        # that margin a 4 px disc's start ellipse and surround ring would be too small.
        shape = np.linalg.inv(4.0 * (cov + 0.25 * np.eye(2)))
        out.append(Candidate(np.array([x + m["m10"] / m["m00"], y + m["m01"] / m["m00"]]),
                             shape, int(area[i]), (x, y, bw, bh),
                             float(m["m00"] / (4.0 * np.pi * np.sqrt(np.linalg.det(cov))))))
    return out, rejected


MAX_LIGHT_CHANGE = 1.0  # x the ring's level: the most uneven light (glare) across a ring


def surround(image, centre, shape, inner=1.3, outer=1.75, min_ring=0.6):
    """Levels of the disc core and of a ring around it: (core mean, ring mean, ring spread),
    or None if the disc or most of the ring lies outside the image.

    The spread is 2.56 x the std of the ring about a plane fitted to it (the 10-90 % range of
    a normal spread): light falling off across the ring is not texture, while a plane
    changing by more than MAX_LIGHT_CHANGE across the ring is an edge, not light, and is not
    removed. A ring cut by the image border is used where it is inside, if that is at least
    `min_ring` of it."""
    h, w = image.shape
    a11, a12, a22 = shape[0, 0], shape[0, 1], shape[1, 1]
    det = a11 * a22 - a12 * a12
    # Semi-major axis: 1 / sqrt of the smaller eigenvalue of the 2x2 A.
    semi = 1.0 / np.sqrt(0.5 * (a11 + a22) - np.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12))
    half = int(np.ceil(outer * semi)) + 1
    u0, v0 = int(round(centre[0])), int(round(centre[1]))
    x_lo, x_hi = max(u0 - half, 0), min(u0 + half + 1, w)
    y_lo, y_hi = max(v0 - half, 0), min(v0 + half + 1, h)
    if not (x_lo < u0 < x_hi - 1 and y_lo < v0 < y_hi - 1):
        return None
    px = np.arange(x_lo, x_hi) - centre[0]
    py = (np.arange(y_lo, y_hi) - centre[1])[:, None]
    rho2 = a11 * px * px + 2 * a12 * px * py + a22 * py * py
    patch = image[y_lo:y_hi, x_lo:x_hi]
    in_ring = (rho2 > inner * inner) & (rho2 < outer * outer)
    cut = x_lo > u0 - half or y_lo > v0 - half or x_hi < u0 + half + 1 or y_hi < v0 + half + 1
    full_ring = np.pi * (outer * outer - inner * inner) / np.sqrt(det)
    if in_ring.sum() < (max(min_ring * full_ring, 6) if cut else 6):
        return None
    if cut and not disc_inside(image.shape, centre, shape, 1.0):
        return None
    ring = patch[in_ring]
    core = patch[rho2 < 0.3]
    if core.size == 0:
        core = patch.ravel()[[rho2.argmin()]]
    rows, cols = np.nonzero(in_ring)
    design = np.stack([np.ones(ring.size), px[cols], py[rows, 0]], axis=1)
    coef = np.linalg.solve(design.T @ design + 1e-9 * np.eye(3), design.T @ ring)
    # Light falls off smoothly across a ring, by up to about its level under glare; a plane
    # steeper than that is an edge beside the disc (a wall in front of it), not light.
    change = np.hypot(coef[1], coef[2]) * 2 * outer * semi / max(abs(ring.mean()), 1e-9)
    light = change <= MAX_LIGHT_CHANGE
    residual = ring - design @ coef if light else ring - ring.mean()
    return float(core.mean()), float(ring.mean()), 2.56 * float(np.std(residual))
