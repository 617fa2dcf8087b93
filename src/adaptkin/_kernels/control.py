r"""Control law (6), damped near singularities: :func:`damped_command`.

The equation's numpy definition is :func:`adaptkin.control.law.damped_solve`; a test holds this
kernel to it.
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
