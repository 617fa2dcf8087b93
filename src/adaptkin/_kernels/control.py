r"""Control law (6), damped near singularities: :func:`damped_command` (square tasks) and
:func:`redundant_command` (more joints than task axes, with a null-space motion).

The equations' numpy definitions are :func:`adaptkin.control.law.damped_solve` and
:func:`adaptkin.control.law.redundant_solve`; tests hold these kernels to them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import (
    cholesky,
    cholesky_solve,
    inverse_frobenius2,
    lu_apply,
    lu_factor,
    lu_solve,
    smallest_singular_value,
)


@njit(cache=True)
def damped_command(
    Jhat: np.ndarray,
    rhs: np.ndarray,
    threshold: float,
    max_damping: float,
    LU: np.ndarray,
    pivots: np.ndarray,
    svd_work: np.ndarray,
    mm: np.ndarray,
    mm2: np.ndarray,
    y: np.ndarray,
    tau: np.ndarray,
) -> float:
    """``Jhat tau = rhs``, damped below ``sigma_min = threshold`` (as
    :func:`adaptkin.control.law.damped_solve`).

    ``sigma_min >= 1 / ||Jhat^-1||_F`` (:func:`~adaptkin._kernels.linalg.inverse_frobenius2`,
    from the LU factors the solve needs anyway) certifies most steps as undamped; only when the
    bound does not is ``sigma_min`` computed (Jacobi). Returns ``sigma_min``, or NaN when it was
    not needed (certified ``>= threshold``).
    """
    m = Jhat.shape[0]
    factored = lu_factor(Jhat, LU, pivots)
    if factored and inverse_frobenius2(LU, pivots, y) * threshold * threshold <= 1.0:
        lu_apply(LU, pivots, rhs, tau)
        return math.nan
    sigma = smallest_singular_value(Jhat, svd_work)
    if sigma >= threshold:  # (an exactly singular Jhat has sigma ~ 0: here only if threshold ~ 0)
        lu_apply(LU, pivots, rhs, tau)
        return sigma
    damping2 = (1.0 - (sigma / threshold) ** 2) * max_damping * max_damping
    for a in range(m):
        for c in range(m):
            s = 0.0
            for k in range(Jhat.shape[1]):
                s += Jhat[a, k] * Jhat[c, k]
            mm[a, c] = s
        mm[a, a] += damping2
    if cholesky(mm, mm2):
        cholesky_solve(mm2, rhs, y)
    else:  # pragma: no cover - J J^T + lambda^2 I is positive definite unless NaN
        lu_solve(mm, rhs, LU, pivots, y)
    for k in range(Jhat.shape[1]):
        s = 0.0
        for a in range(m):
            s += Jhat[a, k] * y[a]
        tau[k] = s
    return sigma


@njit(cache=True)
def redundant_command(
    Jhat: np.ndarray,
    rhs: np.ndarray,
    z: np.ndarray,
    threshold: float,
    max_damping: float,
    svd_work: np.ndarray,
    mm: np.ndarray,
    mm2: np.ndarray,
    y: np.ndarray,
    residual: np.ndarray,
    tau: np.ndarray,
) -> float:
    """``tau = z + J^+ (rhs - Jhat z)``, ``J^+ = Jhat^T (Jhat Jhat^T + lambda^2 I)^-1`` (as
    :func:`adaptkin.control.law.redundant_solve`): ``lambda = 0`` while
    ``sigma_min = sqrt(lambda_min(Jhat Jhat^T)) >= threshold``, damped below.

    ``Jhat`` is (m, n) with m < n; ``mm``, ``mm2``, ``svd_work`` are (m, m), ``y``, ``residual``
    (m,; ``residual`` may be ``rhs`` itself), ``z``, ``tau`` (n,). Returns ``sigma_min``.
    """
    m, n = Jhat.shape
    for a in range(m):
        for c in range(m):
            s = 0.0
            for k in range(n):
                s += Jhat[a, k] * Jhat[c, k]
            mm[a, c] = s
        value = rhs[a]
        for k in range(n):
            value -= Jhat[a, k] * z[k]
        residual[a] = value
    # the singular values of the symmetric positive semi-definite J J^T are its eigenvalues
    sigma = math.sqrt(max(smallest_singular_value(mm, svd_work), 0.0))
    if sigma < threshold:
        damping2 = (1.0 - (sigma / threshold) ** 2) * max_damping * max_damping
        for a in range(m):
            mm[a, a] += damping2
    if cholesky(mm, mm2):
        cholesky_solve(mm2, residual, y)
    else:  # pragma: no cover - only an exactly singular J with max_damping = 0, or NaN
        for a in range(m):
            y[a] = math.nan
    for k in range(n):
        s = z[k]
        for a in range(m):
            s += Jhat[a, k] * y[a]
        tau[k] = s
    return sigma
