"""Subpixel disc centre by a least-squares model fit of the disc's image in a small window.

Model of the intensity at pixel (x, y), both polarities alike (the contrast C carries the sign):

    I = (B + C * Phi(-d / s)) * (1 + gx X + gy Y)

d is the first-order signed distance to the ellipse p^T A p = 1 (p = pixel - centre), i.e.
(p^T A p - 1) / (2 |A p|), taken negative inside; Phi is the normal CDF, so s is the edge blur
(optics plus pixel integration, a Gaussian edge); B is the surround level, B + C the disc level;
gx, gy take up uneven light over the window (it scales both levels, as illumination does).

Only pixels inside a normalised radius `window` of the start ellipse enter the fit: that keeps
the black square's outer edge (at radius 2 for a disc (docs/conventions.md), less where tilted)
out of the model. The fit is Gauss-Newton with Levenberg damping and Huber weights (glare,
an occluding edge or JPEG ringing lose their weight instead of pulling the centre). The centre's
standard deviation comes from the fit's covariance, sigma0^2 (J^T W J)^-1.

Why a model fit and not subpixel edges plus an ellipse fit: at 4-8 px diameter there are too few
edge pixels for a stable conic, and the edge of a blurred small disc lies inside its true edge,
a bias that a model fit absorbs in s. The fit also runs on masked samples (the green photosites
of a Bayer mosaic) without any interpolation.
"""

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

SQRT_2PI = np.sqrt(2.0 * np.pi)
# Angular sectors of the residual test: a disc partly hidden behind an edge, clipped by the
# image circle or the sheet edge, or a shape that is no ellipse (a ring segment, a letter)
# leaves its misfit on some sides only, where the mean over the window dilutes it.
SECTORS = 8
# The fit's own std misses what the model cannot see: the eccentricity of the disc image,
# the model's misfit of small blurred discs, aliasing. Added in quadrature; on the full-size
# synthetic block it makes the normalised errors (error / std) about 1 (bench_detect).
STD_FLOOR_PX = 0.008


@dataclass(frozen=True)
class DiscFit:
    """One disc fit: centre (u, v) px and its std, ellipse, levels, quality; ok + reason."""

    ok: bool
    reason: str
    centre: np.ndarray          # (2,) px
    std: np.ndarray             # (2,) px
    shape: np.ndarray           # (2, 2) A of p^T A p = 1
    inner: float                # disc level
    outer: float                # surround level
    blur_px: float
    rms: float                  # weighted residual RMS
    n_pixels: int
    iterations: int
    side_rms: float = np.nan    # largest residual RMS of one of SECTORS sides, over |contrast|

    @property
    def contrast(self):
        return self.inner - self.outer

    @property
    def axes_px(self):
        """Full axis lengths (minor, major) in px."""
        w = np.linalg.eigvalsh(self.shape)
        return 2.0 / np.sqrt(np.clip(w[::-1], 1e-12, None)) if w.min() > 0 else np.array([0., 0.])

    @property
    def diameter_px(self):
        return float(np.sqrt(np.prod(self.axes_px)))

    @property
    def relative_rms(self):
        return self.rms / max(abs(self.contrast), 1e-12)


def shape_from_axes(a_px, b_px, angle_rad):
    """A of the ellipse with semi-axes a, b (px), the a axis at angle from +u."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([1.0 / a_px**2, 1.0 / b_px**2]) @ rot.T


def disc_inside(image_shape, centre, shape, margin_px):
    """True if the ellipse p^T A p = 1 at `centre`, grown by `margin_px`, lies in the image."""
    # Half extents of an ellipse along u and v: the root of the diagonal of A^-1.
    det = shape[0, 0] * shape[1, 1] - shape[0, 1] ** 2
    ext = np.sqrt(np.array([shape[1, 1], shape[0, 0]]) / det) + margin_px
    h, w = image_shape
    return bool(centre[0] - ext[0] >= -0.5 and centre[0] + ext[0] <= w - 0.5
                and centre[1] - ext[1] >= -0.5 and centre[1] + ext[1] <= h - 0.5)


def semi_minor(shape):
    return 1.0 / np.sqrt(max(np.linalg.eigvalsh(shape).max(), 1e-12))


def _failed(reason, centre, shape, iterations=0):
    nan2 = np.full(2, np.nan)
    return DiscFit(False, reason, np.asarray(centre, float), nan2, np.asarray(shape, float),
                   np.nan, np.nan, np.nan, np.nan, 0, iterations)


def _window(image, valid, centre, shape, window, band_px):
    """Pixel coordinates, values and offsets of the samples inside the fit window."""
    h, w = image.shape
    semi = 1.0 / np.sqrt(max(np.linalg.eigvalsh(shape).min(), 1e-12))
    half = int(np.ceil(window * semi)) + 1
    u0, v0 = int(round(centre[0])), int(round(centre[1]))
    x_lo, x_hi = max(u0 - half, 0), min(u0 + half + 1, w)
    y_lo, y_hi = max(v0 - half, 0), min(v0 + half + 1, h)
    if x_hi - x_lo < 3 or y_hi - y_lo < 3:
        return None
    ys, xs = np.mgrid[y_lo:y_hi, x_lo:x_hi]
    px, py = xs - centre[0], ys - centre[1]
    rho2 = shape[0, 0] * px * px + 2 * shape[0, 1] * px * py + shape[1, 1] * py * py
    keep = rho2 < window * window
    # Large discs: only a band around the edge carries the centre; the plateaus on both sides
    # of the band still fix the levels. Keeps the cost per disc nearly independent of size.
    band = band_px / semi_minor(shape)
    banded = band < 0.6
    if banded:
        rho = np.sqrt(rho2)
        keep &= np.abs(rho - 1.0) < band
    if valid is not None:
        keep &= valid[y_lo:y_hi, x_lo:x_hi]
    # A window cut by the border is fine while the disc and its edge are inside it.
    touches = not disc_inside(image.shape, centre, shape, 0.5 * band_px)
    return (xs[keep].astype(float), ys[keep].astype(float),
            image[y_lo:y_hi, x_lo:x_hi][keep].astype(float), semi, touches, banded)


def _model(theta, xs, ys, scale, origin, need_jacobian=True):
    """Model values and Jacobian (N, 10) for theta = cx, cy, a11, a12, a22, s, B, C, gx, gy."""
    cx, cy, a11, a12, a22, s, b, c, gx, gy = theta
    px, py = xs - cx, ys - cy
    gu, gv = a11 * px + a12 * py, a12 * px + a22 * py
    f = px * gu + py * gv - 1.0
    n = np.sqrt(gu * gu + gv * gv) + 1e-12
    d = f / (2.0 * n)
    t = -d / s  # inside the ellipse d < 0, Phi -> 1: B + C is the disc level
    phi = ndtr(t)
    lx, ly = (xs - origin[0]) / scale, (ys - origin[1]) / scale
    light = 1.0 + gx * lx + gy * ly
    base = b + c * phi
    value = base * light
    if not need_jacobian:
        return value, None
    dens = np.exp(-0.5 * t * t) / SQRT_2PI
    k = -light * c * dens / s  # dI/dd
    inv2n, f2n2 = 1.0 / (2.0 * n), f / (2.0 * n * n)
    # d(d)/dtheta = df/(2n) - f dn/(2n^2), with df, dn per geometric parameter (module doc).
    dd_cx = -2 * gu * inv2n + f2n2 * (gu * a11 + gv * a12) / n
    dd_cy = -2 * gv * inv2n + f2n2 * (gu * a12 + gv * a22) / n
    dd_a11 = px * px * inv2n - f2n2 * gu * px / n
    dd_a12 = 2 * px * py * inv2n - f2n2 * (gu * py + gv * px) / n
    dd_a22 = py * py * inv2n - f2n2 * gv * py / n
    jac = np.empty((xs.size, 10))
    jac[:, 0] = k * dd_cx
    jac[:, 1] = k * dd_cy
    jac[:, 2] = k * dd_a11
    jac[:, 3] = k * dd_a12
    jac[:, 4] = k * dd_a22
    jac[:, 5] = -k * d / s
    jac[:, 6] = light
    jac[:, 7] = light * phi
    jac[:, 8] = base * lx
    jac[:, 9] = base * ly
    return value, jac


def fit_disc(image, centre, shape, *, valid=None, blur_px=0.7, window=1.7, max_iter=20,
             tol_px=1e-4, huber=2.0, gradient_min_px=6.0):
    """Fit the disc model near a start `centre` (u, v) and ellipse `shape` (2x2 A).

    `valid` is an optional boolean mask of usable samples (Bayer green sites). Returns a
    DiscFit; a fit that cannot be trusted has ok False and says why. Large discs are fitted
    twice: the edge band is chosen again around the first result, so a start ellipse that is
    some 20 % off still sees its whole edge.
    """
    start = np.asarray(centre, float)
    theta = None
    shape = np.asarray(shape, float)
    for _ in range(2):
        before = (start if theta is None else theta[:2].copy(), shape)
        band_px = 2.5 + 3.0 * (blur_px if theta is None else min(theta[5], 2.0 * blur_px))
        win = _window(image, valid, start if theta is None else theta[:2], shape, window,
                      band_px)
        if win is None:
            return _failed("window outside the image", start, shape)
        xs, ys, values, semi, touches, banded = win
        if touches:
            return _failed("disc cut by the image border", start, shape)
        if values.size < 12:
            return _failed("too few pixels", start, shape)
        if theta is None:
            theta = _start(xs, ys, values, start, shape, blur_px)
        free = np.ones(theta.size, bool)
        # A light gradient across a small window is indistinguishable from a shift of the
        # disc: fit it only where the window spans enough pixels to tell the two apart.
        free[8:] = semi >= gradient_min_px
        result = _gauss_newton(theta, free, xs, ys, values, semi, max_iter, tol_px, huber)
        if isinstance(result, str):
            return _failed(result, start, shape)
        theta, cost, jac, weights, it = result
        shape = np.array([[theta[2], theta[3]], [theta[3], theta[4]]])
        if not banded and not _window_moved(*before, theta, shape):
            break
    dof = values.size - int(free.sum())
    if dof <= 0:
        return _failed("too few pixels", theta[:2], shape, it)
    sigma2 = cost / dof
    jf = jac[:, free]
    try:
        cov = np.linalg.inv((jf * weights[:, None]).T @ jf) * sigma2
    except np.linalg.LinAlgError:
        return _failed("singular fit", theta[:2], shape, it)
    var = np.diag(cov)[:2]
    std = np.sqrt(np.clip(var, 0.0, None) + STD_FLOOR_PX**2)
    fit = DiscFit(True, "", theta[:2].copy(), std, shape, float(theta[6] + theta[7]),
                  float(theta[6]), float(theta[5]), float(np.sqrt(sigma2)), int(values.size), it,
                  _side_rms(theta, xs, ys, values, semi))
    if not np.all(np.isfinite(var)) or np.any(var <= 0):
        return _replace(fit, "centre not determined by the fit")
    if np.hypot(*(fit.centre - start)) > 0.5 * semi + 1.0:
        return _replace(fit, "centre moved away from the candidate")
    return fit


def _window_moved(start_centre, start_shape, theta, shape):
    """True if the fit ended well away from the ellipse its window was cut for (a start from
    a marker's prediction or a guide, some 20 % off in size or a pixel off in place): that
    window leaves part of the edge out or lets the black square's edge in, so the fit is
    done again in the window of its own result."""
    semi = semi_minor(shape)
    axes = np.linalg.eigvalsh(shape) / np.linalg.eigvalsh(start_shape)
    return bool(np.hypot(*(theta[:2] - start_centre)) > 0.2 * semi
                or np.any(np.abs(axes - 1.0) > 0.2))


def _side_rms(theta, xs, ys, values, semi):
    """Largest RMS of the unweighted residuals over one of SECTORS angular sectors of the
    window (angles in the disc's own, circular frame), relative to the contrast. Small
    windows get fewer sectors (at least 16 samples each), so noise does not pose as misfit."""
    n_sectors = int(np.clip(values.size // 16, 4, SECTORS))
    value, _ = _model(theta, xs, ys, semi, theta[:2], need_jacobian=False)
    res = values - value
    shape = np.array([[theta[2], theta[3]], [theta[3], theta[4]]])
    root = np.linalg.cholesky(shape)  # A = L L^T: L^T p is on the unit circle at the rim
    px, py = xs - theta[0], ys - theta[1]
    angle = np.arctan2(root[1, 1] * py, root[0, 0] * px + root[1, 0] * py)
    sector = ((angle + np.pi) * (n_sectors / (2 * np.pi))).astype(int) % n_sectors
    count = np.bincount(sector, minlength=n_sectors)
    sq = np.bincount(sector, res * res, minlength=n_sectors)
    rms = np.sqrt(sq[count > 0] / count[count > 0])
    return float(rms.max() / max(abs(theta[7]), 1e-12))


def _start(xs, ys, values, centre, shape, blur_px):
    px, py = xs - centre[0], ys - centre[1]
    rho2 = shape[0, 0] * px * px + 2 * shape[0, 1] * px * py + shape[1, 1] * py * py
    core = values[rho2 < 0.25]
    inner = float(np.median(core)) if core.size else float(values[rho2.argmin()])
    ring = values[rho2 > 1.4**2]
    outer = float(np.median(ring)) if ring.size else float(np.median(values))
    return np.array([centre[0], centre[1], shape[0, 0], shape[0, 1], shape[1, 1],
                     max(blur_px, 0.3), outer, inner - outer, 0.0, 0.0])


def _admissible(theta):
    return theta[5] > 0.05 and theta[2] > 0 and theta[4] > 0 and \
        theta[2] * theta[4] - theta[3] ** 2 > 0


def _gauss_newton(theta, free, xs, ys, values, semi, max_iter, tol_px, huber):
    """Levenberg-damped, Huber-weighted Gauss-Newton; (theta, cost, jac, weights, iterations)
    or a reason string."""
    origin = theta[:2].copy()
    weights = np.ones_like(values)
    lam = 1e-3
    value, jac = _model(theta, xs, ys, semi, origin)
    res = values - value
    cost = float(np.sum(weights * res * res))
    it = 0
    while it < max_iter:
        it += 1
        jf = jac[:, free]
        jw = jf * weights[:, None]
        normal = jw.T @ jf
        step = np.zeros(theta.size)
        try:
            step[free] = np.linalg.solve(normal + lam * np.diag(np.diag(normal) + 1e-12),
                                         jw.T @ res)
        except np.linalg.LinAlgError:
            return "singular fit"
        trial = theta + step
        if not _admissible(trial):
            lam *= 10.0
            if lam > 1e6:
                return "fit left the valid ellipse domain"
            continue
        v_new, j_new = _model(trial, xs, ys, semi, origin)
        r_new = values - v_new
        c_new = float(np.sum(weights * r_new * r_new))
        if c_new <= cost:
            # Huber weights from a robust scale of the new residuals (mean absolute
            # residual: as robust as needed here and much cheaper than a median).
            scale = 1.2533 * np.mean(np.abs(r_new)) + 1e-9
            weights = np.minimum(1.0, huber * scale / (np.abs(r_new) + 1e-12))
            theta, jac, res = trial, j_new, r_new
            cost = float(np.sum(weights * res * res))
            lam = max(lam / 10.0, 1e-7)
            if np.hypot(*step[:2]) < tol_px:
                break
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    return theta, cost, jac, weights, it


def _replace(fit, reason):
    return DiscFit(False, reason, fit.centre, fit.std, fit.shape, fit.inner, fit.outer,
                   fit.blur_px, fit.rms, fit.n_pixels, fit.iterations, fit.side_rms)
