"""The reduced camera system S x = b: equilibrated, factorised by Cholesky, or solved by
conjugate gradients preconditioned by an earlier factor.

- Small S (n < LARGE_SYSTEM, a few hundred unknowns: every block of up to ~300 images):
  numpy's LAPACK (Cholesky to test definiteness and give the pivots, LU solves, inverse).
  scipy.linalg is not imported for them: its import costs more CPU (~0.1 s with what it pulls
  in) than all factorisations of such a block together.
- Large S (1,000 images: n = 6,010, 0.3 GB): scipy's LAPACK Cholesky (potrf / potrs / potri,
  n^3 / 3 flops, up to 2 BLAS threads). An LM iteration changes S little, so from the second
  iteration on the step is found by conjugate gradients on the new S preconditioned by the
  last Cholesky factor (a few n^2 products instead of an n^3 factorisation: 2.5 s of CPU per
  factorisation at n = 6,010); only when that does not converge in REUSE_ITERATIONS, S is
  factorised again.
"""

import os

import numpy as np

from pipeline.adjust.threads import blas_limit

LARGE_SYSTEM = 2000  # from this size of S: scipy's Cholesky, 2 BLAS threads, factor reuse
REUSE_ITERATIONS = 25
REUSE_TOLERANCE = 1e-10  # relative residual of the conjugate-gradient solution


def equilibrated(s, null_space=None, overwrite=False):
    """(D S D (+ span of D^-1 null_space), d) with D = diag(S)^-1/2: unit diagonal, so one
    pivot threshold fits unknowns of any unit. `overwrite`: in the memory of s."""
    diag = np.diag(s).copy()
    diag[diag <= 0] = 1.0
    d = 1.0 / np.sqrt(diag)
    scaled = s if overwrite else s.copy()  # in place from here: S of 1,000 images is 0.3 GB
    scaled *= d[:, None]
    scaled *= d[None, :]
    if null_space is not None:
        q, _ = np.linalg.qr(null_space / d[:, None])
        scaled += q @ q.T
    return scaled, d


def blas_threads(n):
    """BLAS threads for dense n x n work: 1 for the small systems of most blocks (threads on
    busy cores spin longer than the work takes), up to 2 past LARGE_SYSTEM, where the
    n^3 / 3 flops of the Cholesky factor dominate an iteration (1,000 images: n = 6,010)."""
    return min(2, os.cpu_count() or 1) if n >= LARGE_SYSTEM else 1


def pcg(matrix, rhs, precondition, tol=REUSE_TOLERANCE, max_iter=REUSE_ITERATIONS):
    """x with matrix @ x = rhs (symmetric positive definite) by preconditioned conjugate
    gradients, or None if |residual| > tol |rhs| after max_iter steps or the matrix shows
    a direction of non-positive curvature."""
    x = np.zeros_like(rhs)
    r = rhs.copy()
    limit = tol * np.linalg.norm(rhs)
    if limit == 0:
        return x
    z = precondition(r)
    p = z.copy()
    rz = r @ z
    for _ in range(max_iter):
        q = matrix @ p
        curvature = p @ q
        if not curvature > 0:
            return None
        alpha = rz / curvature
        x += alpha * p
        r -= alpha * q
        if np.linalg.norm(r) <= limit:
            return x
        z = precondition(r)
        rz, rz_old = r @ z, rz
        p = z + (rz / rz_old) * p
    return None


def _mirror_lower(a, block=512):
    """Copy the lower triangle of a onto its upper one, in place, a band of rows at a time
    (no n x n temporaries: 0.3 GB each at n = 6,010)."""
    n = len(a)
    for start in range(0, n, block):
        end = min(start + block, n)
        a[start:end, end:] = a[end:, start:end].T
        diag = a[start:end, start:end]
        upper = np.triu_indices(end - start, 1)
        diag[upper] = diag.T[upper]


class Factor:
    """Cholesky factor of the equilibrated S (see `equilibrated` and the module docstring).

    With `reuse` (an earlier Factor of a large S of the same size), the factorisation is
    deferred: solve() first tries conjugate gradients preconditioned by that factor."""

    def __init__(self, s, null_space=None, reuse=None, overwrite=False):
        self.n = len(s)
        self.large = self.n >= LARGE_SYSTEM
        scaled, self.d = equilibrated(s, null_space, overwrite)
        self.scaled, self.lower = scaled, None
        self.reused = reuse if (self.large and reuse is not None and reuse.n == self.n
                                and reuse.lower is not None) else None
        if self.reused is None:
            self._factorise()

    def _factorise(self):
        """LinAlgError unless S is positive definite."""
        if self.large:
            from scipy.linalg import cho_factor  # see the module docstring

            with blas_limit(blas_threads(self.n)):
                self.lower = cho_factor(self.scaled, lower=True, overwrite_a=True,
                                        check_finite=False)
            self.scaled = None  # overwritten by the factor
            diagonal = np.diag(self.lower[0])
        else:
            self.lower = np.linalg.cholesky(self.scaled)
            diagonal = np.diag(self.lower)
        pivots = diagonal**2
        if not np.isfinite(pivots).all():
            raise np.linalg.LinAlgError("factor is not finite")
        self.pivots = pivots
        self.reused = None

    def _cho_solve(self, rhs):
        from scipy.linalg import cho_solve

        return cho_solve(self.lower, rhs, check_finite=False)

    def solve(self, rhs):
        """S^-1 rhs for (n,) or (n, m) right-hand sides (a generalised inverse with the null
        space of `equilibrated`). LinAlgError if S is not positive definite."""
        d = self.d.reshape((-1,) + (1,) * (np.ndim(rhs) - 1))
        scaled_rhs = d * rhs
        if self.reused is not None:
            x = pcg(self.scaled, scaled_rhs, self.reused._cho_solve) \
                if np.ndim(rhs) == 1 else None
            if x is not None:
                return d * x
            self._factorise()
        if self.large:
            return d * self._cho_solve(scaled_rhs)
        return d * np.linalg.solve(self.scaled, scaled_rhs)

    def inverse(self):
        """S^-1 from the factor (large S: LAPACK potri, n^3 / 3 after the factorisation)."""
        if self.reused is not None:
            self._factorise()
        if not self.large:
            inv = np.linalg.inv(self.scaled)
            _mirror_lower(inv)  # exactly symmetric, like potri's
        else:
            from scipy.linalg import lapack

            with blas_limit(blas_threads(self.n)):
                inv, info = lapack.dpotri(self.lower[0], lower=1)
            if info != 0:
                raise np.linalg.LinAlgError("inverse of the factor failed")
            _mirror_lower(inv)
        inv *= self.d[:, None]
        inv *= self.d[None, :]
        return inv

    def smallest_pivot(self):
        """min L_ii^2: an upper bound of the smallest eigenvalue, ~0 when S is singular."""
        if self.reused is not None:
            self._factorise()
        return float(self.pivots.min())
