"""The reduced-system solver: numpy and scipy Cholesky paths, factor reuse by conjugate
gradients, the null-space fill of a free network."""

import numpy as np
import pytest

from pipeline.adjust import factor as factor_module
from pipeline.adjust.factor import Factor, _mirror_lower, pcg


def spd(rng, n, scale_spread=6.0):
    a = rng.normal(size=(n, n + 5))
    s = a @ a.T / n + 0.1 * np.eye(n)
    d = 10.0 ** rng.uniform(-scale_spread / 2, scale_spread / 2, n)  # mixed units
    return s * d[:, None] * d[None, :]


@pytest.mark.parametrize("large", [False, True])
def test_solve_and_inverse_are_those_of_s(monkeypatch, large):
    if large:
        monkeypatch.setattr(factor_module, "LARGE_SYSTEM", 10)
    rng = np.random.default_rng(1)
    s = spd(rng, 60)
    f = Factor(s)
    b = rng.normal(size=60)
    np.testing.assert_allclose(s @ f.solve(b), b, rtol=0, atol=1e-8 * np.abs(b).max())
    inv = f.inverse()
    np.testing.assert_allclose(inv, inv.T, rtol=1e-14, atol=0)
    np.testing.assert_allclose(inv @ s, np.eye(60), atol=1e-8)
    rhs = rng.normal(size=(60, 7))
    np.testing.assert_allclose(s @ f.solve(rhs), rhs, atol=1e-8 * np.abs(rhs).max())


def test_a_reused_factor_gives_the_step_of_a_fresh_one(monkeypatch):
    monkeypatch.setattr(factor_module, "LARGE_SYSTEM", 10)
    rng = np.random.default_rng(2)
    s0 = spd(rng, 80)
    change = 1.0 + 0.05 * rng.normal(size=80)
    s1 = s0 * change[:, None] * change[None, :] + np.diag(1e-3 * np.diag(s0))  # next iteration
    old = Factor(s0)
    reused = Factor(s1.copy(), reuse=old)
    assert reused.lower is None  # not factorised
    b = rng.normal(size=80)
    x = reused.solve(b)
    assert reused.lower is None  # conjugate gradients converged
    np.testing.assert_allclose(x, np.linalg.solve(s1, b), rtol=1e-7)


def test_a_reused_factor_of_another_matrix_falls_back_to_factorising(monkeypatch):
    monkeypatch.setattr(factor_module, "LARGE_SYSTEM", 10)
    rng = np.random.default_rng(3)
    old, s1 = Factor(spd(rng, 50)), spd(rng, 50)
    reused = Factor(s1.copy(), reuse=old)
    b = rng.normal(size=50)
    np.testing.assert_allclose(reused.solve(b), np.linalg.solve(s1, b), rtol=1e-7)
    assert reused.lower is not None  # factorised after all


def test_not_positive_definite_is_a_linalg_error(monkeypatch):
    s = np.diag([1.0, 2.0, -1.0])
    with pytest.raises(np.linalg.LinAlgError):
        Factor(s)
    monkeypatch.setattr(factor_module, "LARGE_SYSTEM", 2)
    with pytest.raises(np.linalg.LinAlgError):
        Factor(s)


def test_the_null_space_fill_gives_a_generalised_inverse():
    rng = np.random.default_rng(4)
    h = np.linalg.qr(rng.normal(size=(30, 3)))[0]
    s = spd(rng, 30, 0.0)
    p = np.eye(30) - h @ h.T
    s = p @ s @ p  # singular, null space h
    f = Factor(s, null_space=h)
    b = p @ rng.normal(size=30)  # in the range of s
    np.testing.assert_allclose(s @ f.solve(b), b, atol=1e-9)


def test_pcg_reports_non_convergence():
    rng = np.random.default_rng(5)
    s = spd(rng, 40, 0.0)
    assert pcg(s, rng.normal(size=40), lambda r: r, max_iter=2) is None
    x = pcg(s, np.ones(40), lambda r: np.linalg.solve(s, r))
    np.testing.assert_allclose(s @ x, np.ones(40), atol=1e-9)


def test_mirror_lower_fills_the_upper_triangle():
    a = np.arange(49.0).reshape(7, 7)
    lower = np.tril(a)
    _mirror_lower(a, block=3)
    np.testing.assert_array_equal(a, lower + np.tril(lower, -1).T)
