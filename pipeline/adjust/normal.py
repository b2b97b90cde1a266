"""Normal equations reduced by the Schur complement on the object points.

Whitened observation equations (rows divided by their sigma) J dx = l, split into the reduced
unknowns r (exterior + camera, one local block of 6 + k columns per image) and the points p
(3 columns each). N_pp is block diagonal with 3 x 3 blocks, so the points are eliminated:

    S = N_rr - N_rp N_pp^-1 N_pr,   S dx_r = b_r - N_rp N_pp^-1 b_p,
    dx_p = N_pp^-1 (b_p - N_pr dx_r).

N_rp N_pp^-1 N_pr is summed per pair of images over their common points (pairs.py: one
batched product and a segment sum over all ray pairs), so the cost is linear in the number
of ray pairs, whatever the number of images; the shared camera columns are summed per point.
S is dense: every image pair that shares a point fills a block (in a block where images see
much of the object, nearly all do); it is solved in factor.py.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pipeline.adjust import flex, rigid
from pipeline.adjust.factor import Factor
from pipeline.adjust.pairs import pair_sums
from pipeline.adjust.small import inverse_sym3
from pipeline.errors import ConvergenceError
from pipeline.orient import geometry


@dataclass(frozen=True)
class Linearisation:
    residual_px: np.ndarray  # (N, 2) observed - computed
    valid: np.ndarray        # (N,) the model images the point from the current pose
    rows: np.ndarray         # (N, 2, K + 4) whitened rows [jr | lw | jp], one array (below)
    prior_w: np.ndarray      # (P, 3) 1 / sigma of weighted control points, else 0
    prior_lw: np.ndarray     # (P, 3) whitened reference - current of weighted points

    @property
    def jr(self):
        """(N, 2, K) whitened Jacobian of the reduced unknowns (6 + k local columns)."""
        return self.rows[:, :, :-4]

    @property
    def lw(self):
        """(N, 2) whitened residuals."""
        return self.rows[:, :, -4]

    @property
    def jp(self):
        """(N, 2, 3) whitened Jacobian of the point (0 for fixed points)."""
        return self.rows[:, :, -3:]

    @cached_property
    def cost(self):
        """vTPv: weighted squared residuals of image and control-point observations (once
        per linearisation: the solver asks for it several times per trial)."""
        if not self.valid.all():
            return np.inf
        return float((self.lw**2).sum() + (self.prior_lw**2).sum())


LINEARISE_CHUNK = 16384  # observations per vectorised pass: temporaries stay in cache


def linearise(layout, state):
    """The Linearisation at `state`, in chunks of LINEARISE_CHUNK observations: the two
    dozen (chunk, 2, 3) temporaries of the Jacobian stay in the CPU cache (all at once, a
    block of 600,000 observations took 3 x longer per observation than one of 90,000).
    The rows [jr | lw | jp] of an observation are one array, so that the normal equations
    take every product of them with jp (N_pp, b_p, N_pr) from one batched product and
    N_rr, b_r from one product per image (Normals)."""
    n = len(layout.obs_image)
    est = layout.est_index
    if np.array_equal(est, np.arange(len(est))):
        est = slice(0, len(est))  # every parameter (the usual case): a view, no gather
    uv = np.empty((n, 2))
    valid = np.empty(n, bool)
    nb = 6 * len(layout.board_names)  # rigid boards' pose unknowns (pipeline/adjust/rigid.py)
    nf = 0 if layout.flex is None else 2 * len(layout.flex.names)  # flex (flex.py)
    k = 6 + len(layout.estimated) + nb
    rows = np.empty((n, 2, k + nf + 4))
    d_flex = flex.point_derivative(layout, state) if nf else None
    w = 1.0 / layout.sigma_px
    fixed = ~layout.point_free[layout.obs_point]
    residual = np.empty((n, 2))
    for s in range(0, n, LINEARISE_CHUNK):
        e = min(s + LINEARISE_CHUNK, n)
        a, p = layout.obs_image[s:e], layout.obs_point[s:e]
        uv[s:e], valid[s:e], d_params, d_ext, d_point = geometry.linearise(
            layout.model, layout.sensor, state.points[p], state.rotation[a], state.centre[a],
            state.params[a])
        np.subtract(layout.uv_px[s:e], uv[s:e], out=residual[s:e])
        part = rows[s:e]  # unwhitened [jr | residual | jp], then one multiplication
        part[:, :, :6] = d_ext
        part[:, :, 6:k - nb] = d_params[:, :, est]
        if nb:
            part[:, :, k - nb:k] = rigid.jacobian(layout, state, d_point, slice(s, e))
        if nf:
            part[:, :, k:k + nf] = flex.jacobian(layout, d_flex, d_point, slice(s, e))
        part[:, :, -4] = residual[s:e]
        part[:, :, -3:] = d_point
        part *= w[s:e, :, None]
        if fixed[s:e].any():
            part[fixed[s:e], :, -3:] = 0.0  # a fixed point is no unknown
    prior_w = np.where(layout.weighted[:, None], 1.0 / layout.point_sigma_m, 0.0)
    prior_w = np.nan_to_num(prior_w)
    prior_lw = np.nan_to_num((layout.point_reference - state.points) * prior_w)
    return Linearisation(residual, valid, rows, prior_w, prior_lw)


def matvec(a, b):
    """a (n, i, j) times b (n, j) or (n, j, m), batched. For a vector, a sum of j whole-array
    products (a batched matmul costs ~150 ns per item in overhead, 5 x the arithmetic)."""
    if b.ndim > 2:
        return a @ b
    out = a[:, :, 0] * b[:, None, 0]
    for j in range(1, a.shape[2]):
        out += a[:, :, j] * b[:, None, j]
    return out


def scatter_points(values, layout):
    """(P, ...) sums over each point's observations of values (N, ...)."""
    return layout.point_sums(None, values)


def local_columns(layout):
    """(own, shared) local columns of an image as slices where they are contiguous (a
    common interior: 0:6 and 6:6 + k), else index arrays: slices take views, not copies."""
    out = []
    for mask in (~layout.shared_local, layout.shared_local):
        idx = np.flatnonzero(mask)
        contiguous = len(idx) and idx[-1] - idx[0] + 1 == len(idx)
        out.append(slice(idx[0], idx[-1] + 1) if contiguous else idx)
    return tuple(out)


def point_columns(layout, k):
    """(columns, g) of the rows [jr | lw | jp] (k columns of jr) that are summed per point:
    the g shared columns of jr, lw and jp; a slice where contiguous (a view of the rows)."""
    sel = np.r_[np.arange(k)[layout.shared_local], k:k + 4]
    if np.all(np.diff(sel) == 1):
        return slice(sel[0], sel[-1] + 1), len(sel) - 4
    return sel, len(sel) - 4


PER_IMAGE = 512  # mean observations per image from which one product per image wins


def per_image(layout):
    """Products with the blocks of one image as one BLAS product per image (many observations
    per image), else per observation and summed (the loop's ~40 us per image outweigh the
    ~50 ns per observation it saves below ~500 observations per image)."""
    return len(layout.obs_image) >= PER_IMAGE * max(layout.n_images, 1)


def _image_rows(layout, values, a):
    """values (N, m, ...) of image a's observations as a (n_a m, ...) matrix (a view)."""
    s, e = layout.starts[a], layout.starts[a + 1]
    return values[s:e].reshape((-1,) + values.shape[2:])


class Normals:
    """Normal equations at one linearisation; `reduce(damping)` gives the Schur system.

    N_pr is kept per observation for the image's own columns, wo (N, 3, ko), and summed per
    point for the shared ones, ws (P, 3, g): a (N, 3, 6 + k) array would be 0.46 GB for
    1.2 million observations, most of it the shared camera columns."""

    def __init__(self, layout, lin):
        self.layout, self.lin = layout, lin
        rows, k = lin.rows, lin.rows.shape[2] - 4
        n_r, cols = layout.n_reduced, layout.cols
        self.nrr = np.zeros((n_r, n_r))
        self.br = np.zeros(n_r)
        for a in range(layout.n_images):  # [J_a | l_a]^T [J_a | l_a]: one product per image
            r = _image_rows(layout, rows, a)[:, :k + 1]
            block = r.T @ r
            self.nrr[np.ix_(cols[a], cols[a])] += block[:k, :k]
            self.br[cols[a]] += block[:k, k]
        own, _ = local_columns(layout)
        # Per point, sum_i jp_i^T [jr_i(shared) | l_i | jp_i]: one matmul over the rows of
        # each point's observations (sums.IndexSums.products); per observation jp_i^T jr_i
        # of the image's own columns.
        sel, g = point_columns(layout, k)
        sums = layout.point_sums.products(rows, slice(k + 1, k + 4), sel)
        npp = np.ascontiguousarray(sums[:, :, g + 1:])
        npp[:, [0, 1, 2], [0, 1, 2]] += lin.prior_w**2
        npp[~layout.point_free] = np.eye(3)  # fixed points: placeholders, never used
        self.npp = npp
        self.bp = sums[:, :, g] + lin.prior_w * lin.prior_lw
        self.wo = np.swapaxes(lin.jp, 1, 2) @ lin.jr[:, :, own]
        self.ws = np.ascontiguousarray(sums[:, :, :g])

    def check_points_determined(self):
        """ConvergenceError for points whose rays are (nearly) parallel: a singular block."""
        layout = self.layout
        npp = self.npp[layout.point_free]
        # Only a block with det <= 1e-12 trace^3 can have l_min <= 1e-12 l_max (l_min >= det /
        # l_max^2 >= det / trace^2): the eigenvalues of the rest are not needed.
        trace = np.einsum("pii->p", npp)
        suspect = np.flatnonzero(np.linalg.det(npp) <= 1e-12 * trace**3)
        weak = np.zeros(len(npp), bool)
        if len(suspect):
            values = np.linalg.eigvalsh(npp[suspect])
            weak[suspect] = values[:, 0] <= 1e-12 * values[:, 2]
        if weak.any():
            ids = [layout.point_ids[p] for p in np.flatnonzero(layout.point_free)[weak]]
            raise ConvergenceError(f"points {', '.join(ids[:5])}{' ...' if len(ids) > 5 else ''} "
                                   "cannot be intersected (their rays are parallel); leave them "
                                   "out or add images from other positions")

    def diagonal(self):
        """Diagonals of N_rr and N_pp (P, 3): the step scale of the convergence test."""
        return np.diag(self.nrr), np.einsum("pii->pi", self.npp)

    def reduce(self, damping=0.0):
        """The Schur system with Marquardt damping N + damping * diag(N)."""
        layout = self.layout
        npp = self.npp.copy()
        npp[:, [0, 1, 2], [0, 1, 2]] *= 1.0 + damping
        ninv = inverse_sym3(npp)
        vo = np.take(ninv, layout.obs_point, axis=0) @ self.wo  # N_pp^-1 N_pr, own (N, 3, ko)
        vs = ninv @ self.ws                                     # shared, per point (P, 3, g)
        s = self.nrr.copy()
        s[np.diag_indices_from(s)] *= 1.0 + damping
        plan, own = layout.plan, layout.own_cols
        if plan.n_pairs:
            blocks = pair_sums(plan, vo, self.wo)
            rows, cols = own[plan.pair_a][:, :, None], own[plan.pair_b][:, None, :]
            s[rows, cols] -= blocks
            off = plan.pair_a != plan.pair_b
            s[cols[off], rows[off]] -= blocks[off]  # the (b, a) blocks, transposed
        sc = layout.shared_cols
        if len(sc):
            own_shared = np.empty((layout.n_images, vo.shape[2], len(sc)))
            for a in range(layout.n_images):  # gathered per image: no (N, 3, g) copy of ws
                pts = layout.obs_point[layout.starts[a]:layout.starts[a + 1]]
                own_shared[a] = _image_rows(layout, vo, a).T \
                    @ np.take(self.ws, pts, axis=0).reshape(-1, len(sc))
            s[own[:, :, None], sc] -= own_shared
            s[sc[:, None], own[:, None, :]] -= np.swapaxes(own_shared, 1, 2)
            s[np.ix_(sc, sc)] -= vs.reshape(-1, len(sc)).T @ self.ws.reshape(-1, len(sc))
        s += s.T
        s *= 0.5
        return Reduced(self, s, ninv, vo, vs)


@dataclass
class Reduced:
    normals: Normals
    s: np.ndarray      # (n_r, n_r) Schur complement
    ninv: np.ndarray   # (P, 3, 3) inverse (damped) point blocks
    vo: np.ndarray     # (N, 3, ko) N_pp^-1 N_pr per observation, the image's own columns
    vs: np.ndarray     # (P, 3, g) N_pp^-1 N_pr per point, the shared columns

    def reduce_rhs(self, b_r, b_p):
        """b_r - N_rp N_pp^-1 b_p for (n_r, ...) and (P, 3, ...) right-hand sides."""
        layout = self.normals.layout
        out = b_r.copy()
        own, starts = layout.own_cols, layout.starts
        if per_image(layout):
            for a in range(layout.n_images):  # one product per image
                pts = layout.obs_point[starts[a]:starts[a + 1]]
                bp_a = np.take(b_p, pts, axis=0).reshape((-1,) + b_p.shape[2:])
                out[own[a]] -= _image_rows(layout, self.vo, a).T @ bp_a
        else:  # per observation, summed per image
            vb = matvec(np.swapaxes(self.vo, 1, 2), np.take(b_p, layout.obs_point, axis=0))
            seen = starts[:-1] < starts[1:]  # reduceat gives an empty segment its next item
            out[own[seen]] -= np.add.reduceat(vb, starts[:-1][seen], axis=0)
        sc = layout.shared_cols
        if len(sc):
            flat = b_p.reshape((-1,) + b_p.shape[2:])
            out[sc] -= self.vs.reshape(-1, len(sc)).T @ flat
        return out

    def back_substitute(self, x_r, b_p):
        """N_pp^-1 (b_p - N_pr x_r)."""
        layout = self.normals.layout
        normals = self.normals
        own, extra = layout.own_cols, x_r.shape[1:]
        if per_image(layout):
            wx = np.empty((len(layout.obs_point), 3) + extra)
            for a in range(layout.n_images):  # N_pr x_r, own columns: one product per image
                s, e = layout.starts[a], layout.starts[a + 1]
                wx[s:e] = (_image_rows(layout, normals.wo, a) @ x_r[own[a]]).reshape(
                    (-1, 3) + extra)
        else:
            wx = matvec(normals.wo, np.take(x_r[own], layout.obs_image, axis=0))
        wx = scatter_points(wx, layout)
        sc = layout.shared_cols
        if len(sc):
            wx += (normals.ws.reshape(-1, len(sc)) @ x_r[sc]).reshape(wx.shape)
        return matvec(self.ninv, b_p - wx)

    def factor(self, null_space=None, reuse=None, overwrite=False):
        """Factorise S, equilibrated; with `null_space` (n_r, d) the datum defect is filled
        by adding its orthonormalised span, which gives a generalised inverse of S. With
        `reuse` (an earlier Factor of a similar S), a large S is solved by conjugate
        gradients preconditioned by that factor instead (factor.py). `overwrite`: S may be
        scaled in place (it is 0.3 GB at 1,000 images; s is then no longer S)."""
        return Factor(self.s, null_space, reuse, overwrite)

    def solve(self, factor):
        """Step (dx_r, dx_p) for the normal equations' own right-hand side."""
        x_r = factor.solve(self.reduce_rhs(self.normals.br, self.normals.bp))
        return x_r, self.back_substitute(x_r, self.normals.bp)
