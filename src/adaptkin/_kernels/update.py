r"""Update law (11), stepped implicitly, with its operator cached: :func:`implicit_update`.

The equation's numpy definition is :func:`adaptkin.estimation.laws.update_law_step`; a test holds
this kernel to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .linalg import cholesky, cholesky_solve, lu_inverse, lu_solve


@njit(cache=True)
def implicit_update(
    A: np.ndarray,
    cu: np.ndarray,
    G: np.ndarray,
    uf: np.ndarray,
    ui: np.ndarray,
    gamma: np.ndarray,
    learning_gain: float,
    phi: np.ndarray,
    h: float,
    W: np.ndarray,
    e: np.ndarray,
    S: np.ndarray,
    b: np.ndarray,
    version: int,
    lhs: np.ndarray,
    spd: np.ndarray,
    lu_work: np.ndarray,
    pivots: np.ndarray,
    column: np.ndarray,
    wte: np.ndarray,
    rhs: np.ndarray,
    out: np.ndarray,
) -> None:
    r"""``out = phihat+`` of update law (11) stepped implicitly over ``h`` (before projection):
    ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``.

    The operator ``A = (I + h k_cl Gamma S)^-1``, ``cu = h k_cl A Gamma b``, ``G = h A Gamma``
    is cached for ``(version, h)`` (``ui = [version, built]``, ``uf = [h]``; ``h`` within 1e-9
    relative): a step with a new key solves directly, the second with the same key builds the
    operator, later ones apply it (:class:`adaptkin.estimation.laws.ImplicitUpdate`).
    Scratch: ``lhs``, ``spd``, ``lu_work`` (p, p), ``pivots`` (p,) int, ``column``, ``wte``,
    ``rhs`` (p,).
    """
    p = phi.shape[0]
    m = e.shape[0]
    for a in range(p):
        s = 0.0
        for r in range(m):
            s += W[r, a] * e[r]
        wte[a] = s
    same = ui[0] == version and abs(uf[0] - h) <= 1e-9 * h
    if same and ui[1] == 1:
        for a in range(p):
            s = cu[a]
            for c in range(p):
                s += A[a, c] * phi[c] - G[a, c] * wte[c]
            out[a] = s
        return
    hk = h * learning_gain
    if not same:
        ui[0], ui[1], uf[0] = version, 0, h
        # (I + h k Gamma S) phi+ = r  <=>  (Gamma^-1 + h k S) phi+ = Gamma^-1 r, symmetric
        # positive definite for a positive semi-definite S: Cholesky, half the work of LU
        for a in range(p):
            for c in range(p):
                spd[a, c] = hk * S[a, c]
            spd[a, a] += 1.0 / gamma[a]
            rhs[a] = phi[a] / gamma[a] + h * (learning_gain * b[a] - wte[a])
        if cholesky(spd, lhs):
            cholesky_solve(lhs, rhs, out)
            return
        for a in range(p):  # pragma: no cover - S not positive semi-definite (rounding)
            g = hk * gamma[a]
            for c in range(p):
                lhs[a, c] = g * S[a, c]
            lhs[a, a] += 1.0
            rhs[a] = phi[a] + h * (learning_gain * gamma[a] * b[a] - gamma[a] * wte[a])
        lu_solve(lhs, rhs, lu_work, pivots, out)
        return
    for a in range(p):
        g = hk * gamma[a]
        for c in range(p):
            lhs[a, c] = g * S[a, c]
        lhs[a, a] += 1.0
    lu_inverse(lhs, lu_work, pivots, column, A)
    for a in range(p):
        s = 0.0
        for c in range(p):
            s += A[a, c] * (hk * gamma[c] * b[c])
            G[a, c] = A[a, c] * (h * gamma[c])
        cu[a] = s
    ui[1] = 1
    for a in range(p):
        s = cu[a]
        for c in range(p):
            s += A[a, c] * phi[c] - G[a, c] * wte[c]
        out[a] = s
