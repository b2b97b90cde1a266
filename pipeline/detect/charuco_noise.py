"""The image noise of one image as a function of intensity, var(I) = a I + b (shot noise plus
read and quantisation noise), for the precision of ChArUco corners (docs/charuco.md).

Estimated from the image itself: the high-pass h = I - mean of its 4 neighbours has
var(h) = 1.25 var(I) where the image is flat. Flat pixels are those whose gradient is within 3
noise sigmas (iterated from a global estimate); their h is binned by intensity, each bin's sigma
taken from its median absolute deviation, and a, b fitted to the bins (least squares weighted
by the pixels in each bin).
"""

import numpy as np

N_BINS = 24
MIN_PER_BIN = 200
MIN_VARIANCE = 1e-10


def noise_model(image, step=4):
    """(a, b) of var(I) = a I + b for a float image (H, W), from every `step`-th row."""
    img = np.asarray(image, np.float32)[::step]
    inner = img[1:-1, 1:-1]
    mean4 = (img[:-2, 1:-1] + img[2:, 1:-1] + img[1:-1, :-2] + img[1:-1, 2:]) / 4
    h = (inner - mean4).ravel()
    grad2 = (((img[1:-1, 2:] - img[1:-1, :-2]) / 2) ** 2
             + ((img[2:, 1:-1] - img[:-2, 1:-1]) / 2) ** 2).ravel()
    level = mean4.ravel()
    a, b = 0.0, (1.4826 * np.median(np.abs(h))) ** 2 / 1.25
    for _ in range(3):
        var = np.maximum(a * level + b, MIN_VARIANCE)
        flat = grad2 < 9.0 * var  # |grad|^2 of noise alone is ~ var (two halves of var / 2)
        if flat.sum() < MIN_PER_BIN:
            break
        edges = np.unique(np.quantile(level[flat], np.linspace(0, 1, N_BINS + 1)))
        which = np.clip(np.searchsorted(edges, level[flat], side="right") - 1, 0,
                        len(edges) - 2)
        x, y, w = [], [], []
        for k in range(len(edges) - 1):
            hk = h[flat][which == k]
            if len(hk) >= MIN_PER_BIN:
                x.append(level[flat][which == k].mean())
                y.append((1.4826 * np.median(np.abs(hk - np.median(hk)))) ** 2 / 1.25)
                w.append(len(hk))
        if len(x) < 2:
            break
        design = np.stack([np.array(x), np.ones(len(x))], -1) * np.sqrt(w)[:, None]
        a, b = np.linalg.lstsq(design, np.array(y) * np.sqrt(w), rcond=None)[0]
        a, b = max(float(a), 0.0), max(float(b), MIN_VARIANCE)
    return float(a), float(b)
