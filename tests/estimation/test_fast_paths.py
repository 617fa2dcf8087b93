"""The hot path's shortcuts give the results of the plain computations they replace."""

from __future__ import annotations

import numpy as np

from adaptkin.control.law import damped_solve
from adaptkin.estimation.laws import ImplicitUpdate, update_law_step


def test_cached_implicit_update_equals_the_plain_implicit_step():
    rng = np.random.default_rng(5)
    p, m = 6, 3
    gamma = rng.uniform(0.2, 1.0, p)
    update = ImplicitUpdate(gamma, 1e4)
    phi = rng.normal(0, 0.1, p)
    S = b = None
    version = 0
    for k in range(60):
        if k % 7 == 0:  # a stack change: new S, b and version (cache invalidated)
            A = rng.normal(0, 0.3, (10, p))
            S, b = A.T @ A, A.T @ rng.normal(0, 0.1, 10)
            version += 1
        h = 1e-3 * (1 + 1e-13 * rng.normal()) if k % 11 else 2e-3  # jitter, and a longer step
        W, e = rng.normal(0, 0.1, (m, p)), rng.normal(0, 1e-3, m)
        expected = update_law_step(phi, h, gamma, W, e, 1e4, S, b)
        phi_next = update.step(phi, h, W, e, S, b, version)
        np.testing.assert_allclose(phi_next, expected, rtol=1e-9, atol=1e-12)
        phi = phi_next


def test_lapack_damped_solve_equals_numpy_svd_and_solve():
    rng = np.random.default_rng(6)
    for n in (2, 3, 6):
        J, rhs = rng.normal(size=(n, n)), rng.normal(size=n)
        tau, sigma = damped_solve(J, rhs, 1e-3, 1e-2)
        assert np.isclose(sigma, np.linalg.svd(J, compute_uv=False)[-1], rtol=1e-12)
        np.testing.assert_allclose(tau, np.linalg.solve(J, rhs), rtol=1e-10)
