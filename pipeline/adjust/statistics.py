"""Precision of an adjusted block: cofactors from the inverse normal matrix, sigma0,
normalised residuals, correlations, check-point comparison.

Only what is needed is formed: the reduced block M = S^-1 (exterior + camera), the 3 x 3
diagonal blocks of the points, and the 2 x 2 diagonal blocks of the residual cofactor matrix
Qvv = P^-1 - A Q A^T, per observation, from M, the point blocks and the coupling blocks Q_rp
(per observation for the image's own columns, summed per image pair like the Schur
complement; per point for the shared ones).
"""

from dataclasses import dataclass

import numpy as np

from pipeline.adjust.datum import constraint_rhs, null_space, s_transform
from pipeline.adjust.factor import equilibrated
from pipeline.adjust.normal import local_columns, point_columns, scatter_points
from pipeline.adjust.pairs import ray_products
from pipeline.errors import ConvergenceError
from pipeline.orient.geometry import similarity_transform


@dataclass(frozen=True)
class Covariance:
    m: np.ndarray          # (n_r, n_r) cofactors of exterior + camera unknowns
    qpp: np.ndarray        # (P, 3, 3) cofactors of the points (0 for fixed points)
    qvv: np.ndarray        # (N, 2) diagonal of the whitened residual cofactor matrix
    variance_factor: float  # vTPv / r
    redundancy: int

    @property
    def s0(self):
        return float(np.sqrt(self.variance_factor))


def reduced_labels(layout):
    names = ("X0", "Y0", "Z0", "rx", "ry", "rz")
    labels = [f"{n}@{img}" for img in layout.images for n in names]
    return labels + [name if img is None else f"{name}@{img}" for name, img in layout.cam_labels]


def _weak_parameters(layout, vector):
    labels = reduced_labels(layout)
    top = np.argsort(-np.abs(vector))[:3]
    return ", ".join(labels[i] for i in top)


def _point_blocks(layout, reduced, m):
    """Q_pp diagonal blocks (P, 3, 3), and Q_pr = Q_rp^T: per observation for the image's
    own columns (N, 3, ko), per point for the shared ones (P, 3, g), or None.

    Q_pr(i) = -sum_j V_j M(a_j, a_i) over the rays j of observation i's point, with
    V = N_pp^-1 N_pr; then Q_pp = N_pp^-1 - sum_i Q_pr(i) V_i^T. The image-own columns need
    the M blocks of image pairs (pairs.ray_products); the shared ones are the same for every
    observation of a point. Every product with a block of M is one BLAS product per image or
    image pair.
    """
    vo, vs, pt, starts = reduced.vo, reduced.vs, layout.obs_point, layout.starts
    own, plan, sc, ko = layout.own_cols, layout.plan, layout.shared_cols, vo.shape[2]
    if plan.n_pairs:
        m_pairs = m[own[plan.pair_a][:, :, None], own[plan.pair_b][:, None, :]]
        qpr_own = ray_products(plan, vo, m_pairs)
        np.negative(qpr_own, out=qpr_own)
    else:
        qpr_own = np.zeros(vo.shape)
    qpp = reduced.ninv.copy()
    qpr_shared = None
    if len(sc):
        m_os = m[own[:, :, None], sc]  # (n_images, ko, g)
        per_obs = np.empty((len(vo), 3, len(sc)))  # V_i M(own of a_i, shared)
        for a in range(layout.n_images):  # per image: one product each, no gather of M
            s, e = starts[a], starts[a + 1]
            vs_a = np.take(vs, pt[s:e], axis=0).reshape(-1, len(sc))
            qpr_own[s:e] -= (vs_a @ m_os[a].T).reshape(-1, 3, ko)
            per_obs[s:e] = (vo[s:e].reshape(-1, ko) @ m_os[a]).reshape(-1, 3, len(sc))
        q_shared = scatter_points(per_obs, layout)
        del per_obs
        q_shared += (vs.reshape(-1, len(sc)) @ m[np.ix_(sc, sc)]).reshape(q_shared.shape)
        qpp += q_shared @ np.swapaxes(vs, 1, 2)
        qpr_shared = np.negative(q_shared, out=q_shared)
    qpp -= scatter_points(qpr_own @ np.swapaxes(vo, 1, 2), layout)
    qpp[~layout.point_free] = 0.0
    return qpp, qpr_own, qpr_shared


def _residual_cofactors(layout, lin, m, qpr_own, qpr_shared, qpp):
    """1 - diag(A Q A^T) per observation (N, 2): only the diagonal of each 2 x 2 block,
    image by image (its temporaries stay in the cache; no (N, 3, 6 + k) Q_pr)."""
    rows, pt, starts = lin.rows, layout.obs_point, layout.starts
    k = rows.shape[2] - 4
    own, _ = local_columns(layout)
    sel, g = point_columns(layout, k)
    # Per point, [Q_pr(shared) | 0 | Q_pp / 2] against the rows' [jr(shared) | lw | jp]:
    # 2 J_r Q_rp J_p^T + J_p Q_pp J_p^T, diagonal, is (Q_pr J_r^T + Q_pp J_p^T / 2) . J_p^T, twice
    per_point = np.zeros((layout.n_points, 3, g + 4))
    if g:
        per_point[:, :, :g] = qpr_shared
    per_point[:, :, g + 1:] = 0.5 * qpp
    diag = np.empty((len(rows), 2))
    for a in range(layout.n_images):
        s, e = starts[a], starts[a + 1]
        r = rows[s:e]
        flat = r.reshape(-1, k + 4)[:, :k]
        m_aa = m[np.ix_(layout.cols[a], layout.cols[a])]  # J_a M_aa J_a^T
        d = np.einsum("ij,ij->i", flat @ m_aa, flat).reshape(-1, 2)
        u = qpr_own[s:e] @ np.swapaxes(r[:, :, own], 1, 2)
        u += np.take(per_point, pt[s:e], axis=0) @ np.swapaxes(r[:, :, sel], 1, 2)
        d += 2.0 * np.einsum("nkr,nrk->nr", u, r[:, :, k + 1:])
        diag[s:e] = d
    return 1.0 - diag


def covariance(layout, state, lin, normals):
    """Cofactors at the solution; ConvergenceError naming the parameters if singular."""
    normals.check_points_determined()
    reduced = normals.reduce(0.0)
    free = layout.datum_defect > 0
    h_r, h_p = null_space(layout, state) if free else (None, None)
    try:
        factor = reduced.factor(h_r)
        singular = factor.smallest_pivot() < 1e-12
    except np.linalg.LinAlgError:
        singular = True
    if singular:
        vector = np.linalg.eigh(equilibrated(reduced.s, h_r)[0])[1][:, 0]
        raise ConvergenceError(f"geometry too weak: {_weak_parameters(layout, vector)} cannot "
                               "be determined; fix parameters or add images or points")
    m = factor.inverse()
    qpp, qpr_own, qpr_shared = _point_blocks(layout, reduced, m)
    qvv = _residual_cofactors(layout, lin, m, qpr_own, qpr_shared, qpp)
    if free:
        g_p = constraint_rhs(layout, h_p)
        y_r = factor.solve(reduced.reduce_rhs(np.zeros((layout.n_reduced, 7)), g_p))
        y_p = reduced.back_substitute(y_r, g_p)
        m, qpp = s_transform(m, qpp, h_r, h_p, y_r, y_p, g_p)
    redundancy = layout.n_equations() - layout.n_unknowns() + layout.datum_defect
    return Covariance(m, qpp, np.clip(qvv, 0.0, 1.0), lin.cost / max(redundancy, 1),
                      redundancy)


def normalised_residuals(lin, cov):
    """Normalised residuals per coordinate (N, 2): Baarda's w = v / (sigma sqrt(qvv)) with
    the a priori sigma, divided by the robust a posteriori s0 (1.4826 median |w|) where that
    exceeds 1. So a model that does not fit (or a sigma_px set too small) is not "cleaned" of
    its misfit: only observations that stand out from the bulk of the residuals are tested
    out. 0 where an observation has no redundancy (qvv ~ 0)."""
    testable = cov.qvv > 1e-10
    w = np.abs(lin.lw) / np.sqrt(np.where(testable, cov.qvv, np.inf))
    scale = 1.4826 * np.median(w[testable]) if testable.any() else 1.0
    return w / max(1.0, scale)


def correlations(m, labels, offset, threshold=0.7):
    """Every pair of camera unknowns with |r| >= threshold, strongest first."""
    block = m[offset:, offset:]
    std = np.sqrt(np.clip(np.diag(block), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = block / np.outer(std, std)
    i, j = np.triu_indices(len(block), 1)
    keep = np.isfinite(r[i, j]) & (np.abs(r[i, j]) >= threshold)
    pairs = [{"a": labels[a], "b": labels[b], "r": float(r[a, b])}
             for a, b in zip(i[keep], j[keep])]
    return sorted(pairs, key=lambda p: -abs(p["r"]))


def check_point_differences(adjusted, reference, fit_mask, compare_mask, transform):
    """Differences adjusted - reference (m) at compare_mask points, after the similarity
    transform fitted on fit_mask when `transform` (free network). None if not possible."""
    points = adjusted
    if transform:
        fit = similarity_transform(adjusted[fit_mask], reference[fit_mask])
        if fit is None:
            return None
        s, rot, t = fit
        points = s * adjusted @ rot.T + t
    return points[compare_mask] - reference[compare_mask]
