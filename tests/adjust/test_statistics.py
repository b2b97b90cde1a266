"""The sparse cofactors (Schur complement, S-transformation, Qvv blocks) against dense algebra
on a small block."""

import dataclasses

import numpy as np
import pytest

from pipeline.adjust import normal
from pipeline.adjust.datum import null_space
from pipeline.adjust.normal import Normals, linearise
from pipeline.adjust.prepare import prepare
from pipeline.adjust.solver import levenberg_marquardt
from pipeline.adjust.statistics import covariance
from pipeline.config import AdjustmentConfig
from tests.blocks import room_block


def dense_jacobian(layout, lin):
    """Full whitened Jacobian (2N + 3 weighted points, n_r + 3P)."""
    n, n_r = len(layout.obs_image), layout.n_reduced
    jac = np.zeros((2 * n, n_r + 3 * layout.n_points))
    cols = layout.cols[layout.obs_image]
    for i in range(n):
        jac[2 * i:2 * i + 2, cols[i]] += lin.jr[i]
        p = layout.obs_point[i]
        jac[2 * i:2 * i + 2, n_r + 3 * p:n_r + 3 * p + 3] = lin.jp[i]
    prior = []
    for p in np.flatnonzero(layout.weighted):
        rows = np.zeros((3, jac.shape[1]))
        rows[:, n_r + 3 * p:n_r + 3 * p + 3] = np.diag(lin.prior_w[p])
        prior.append(rows)
    jac = np.vstack([jac] + prior)
    free = np.concatenate([np.ones(n_r, bool), np.repeat(layout.point_free, 3)])
    return jac[:, free], free


@pytest.mark.parametrize("per_image", [True, False])
@pytest.mark.parametrize("datum, interior", [("free", "common"), ("control", "common"),
                                             ("free", "per_image_io"), ("control", "per_image")])
def test_cofactors_match_dense_inverse(monkeypatch, datum, interior, per_image):
    # both ways of the products with an image's blocks (normal.per_image)
    monkeypatch.setattr(normal, "PER_IMAGE", 0 if per_image else 10**9)
    block = room_block(np.random.default_rng(4), n_points=40, noise_px=0.1, n_images=4)
    ref = block.reference
    sigma = ref.sigma_m.copy()
    sigma[:10] = 0.003  # weighted control points (used with datum control)
    roles = ["control"] * 25 + ["check"] * (len(ref.ids) - 25)  # free points in both datums
    ref = dataclasses.replace(ref, sigma_m=sigma, roles=tuple(roles))
    # Per-image interiors: fewer parameters, so the 4-image block still determines them.
    few = {} if interior == "common" else {"parameters": ("c", "x0", "y0", "A1", "A2", "A3")}
    settings = AdjustmentConfig(datum=datum, outlier_rejection=False, interior=interior, **few)
    layout, state, _ = prepare(block.observations, ref, block.camera, settings)
    state, lin, normals, _ = levenberg_marquardt(layout, state)
    cov = covariance(layout, state, lin, normals)
    jac, free = dense_jacobian(layout, lin)
    n = jac.T @ jac
    n_r = layout.n_reduced
    if datum == "free":  # inner constraints on the datum points: bordered normal matrix
        h_r, h_p = null_space(layout, state)
        g = np.zeros((len(free), 7))
        g[n_r:] = np.where(layout.in_datum[:, None, None], h_p, 0).reshape(-1, 7)
        g = g[free]
        border = np.block([[n, g], [g.T, np.zeros((7, 7))]])
        q = np.linalg.inv(border)[:len(n), :len(n)]
    else:
        q = np.linalg.inv(n)
    np.testing.assert_allclose(cov.m, q[:n_r, :n_r], rtol=1e-6, atol=1e-9 * np.abs(q).max())
    free_pts = np.flatnonzero(layout.point_free)
    dense_pp = np.array([q[n_r + 3 * k:n_r + 3 * k + 3, n_r + 3 * k:n_r + 3 * k + 3]
                         for k in range(len(free_pts))])
    np.testing.assert_allclose(cov.qpp[free_pts], dense_pp, rtol=1e-6, atol=1e-12)
    qvv = 1 - np.einsum("ij,jk,ik->i", jac, q, jac)
    np.testing.assert_allclose(cov.qvv.ravel(), qvv[:2 * len(layout.obs_image)], atol=1e-8)
    redundancy = jac.shape[0] - jac.shape[1] + (7 if datum == "free" else 0)
    assert cov.redundancy == redundancy == pytest.approx(qvv.sum())


def test_normal_equations_reduce_consistently():
    """The Schur step equals the dense Gauss-Newton step."""
    block = room_block(np.random.default_rng(5), n_points=30, noise_px=0.5, n_images=3)
    settings = AdjustmentConfig(datum="control", outlier_rejection=False)
    layout, state, _ = prepare(block.observations, block.reference, block.camera, settings)
    lin = linearise(layout, state)
    normals = Normals(layout, lin)
    reduced = normals.reduce(0.0)
    x_r, x_p = reduced.solve(reduced.factor())
    jac, _ = dense_jacobian(layout, lin)
    dense = np.linalg.lstsq(jac, lin.lw.ravel(), rcond=None)[0]
    np.testing.assert_allclose(x_r, dense[:layout.n_reduced], rtol=1e-6,
                               atol=1e-9 * np.abs(dense).max())
