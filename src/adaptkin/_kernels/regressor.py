r"""The regressor products of :mod:`adaptkin.model.regressor`, from one Pinocchio pass.

Inputs: ``J6`` (6, nv) the task frame's Jacobian (``LOCAL_WORLD_ALIGNED``), ``K`` the frame
kinematic regressor (6, 6 (njoints - 1)) (unused when no parameter needs it), ``H`` (4, 4) the
frame's world pose. Per parameter ``k``: ``kcol[k]`` the column of ``K`` where the translation
block ``R_P M_c.rotation`` of its parent joint's child ``c`` starts (``-1``: the parent is the
frame's own joint and ``R_f`` is used), ``u[k]`` the constant vector with
``R_P u_p = block u[k]``; ``moves[k, j]`` 1 when active joint ``j`` rotates parameter ``k``.

.. math::  Y_{r k} = (R\,u_k)_{a_r},\quad
    B_{r k j} = \mathrm{moves}_{k j}\,(\omega_j \times R\,u_k)_{a_r},\quad
    c = x - Y \phi_0

with ``a_r`` the position axis of task row ``r`` (orientation rows are zero in ``x``, ``Y``,
``c``, ``B``) and ``omega_j = J6[3:, v_j]`` the world axis of active joint ``j``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def regressor_eval(
    J6: np.ndarray,
    K: np.ndarray,
    H: np.ndarray,
    kcol: np.ndarray,
    u: np.ndarray,
    moves: np.ndarray,
    rows: np.ndarray,
    vcols: np.ndarray,
    phi0: np.ndarray,
    x_out: np.ndarray,
    Y_out: np.ndarray,
    c_out: np.ndarray,
    J_out: np.ndarray,
    B_out: np.ndarray,
) -> None:
    """Write ``x_nominal``, ``Y``, ``c``, ``J_nominal`` and ``B`` (see the module docstring)."""
    p = u.shape[0]
    m = rows.shape[0]
    n = vcols.shape[0]
    for r in range(m):
        row = rows[r]
        for j in range(n):
            J_out[r, j] = J6[row, vcols[j]]
        x_out[r] = H[row, 3] if row < 3 else 0.0
    for k in range(p):
        col = kcol[k]
        u0, u1, u2 = u[k, 0], u[k, 1], u[k, 2]
        if col < 0:
            y0 = H[0, 0] * u0 + H[0, 1] * u1 + H[0, 2] * u2
            y1 = H[1, 0] * u0 + H[1, 1] * u1 + H[1, 2] * u2
            y2 = H[2, 0] * u0 + H[2, 1] * u1 + H[2, 2] * u2
        else:
            y0 = K[0, col] * u0 + K[0, col + 1] * u1 + K[0, col + 2] * u2
            y1 = K[1, col] * u0 + K[1, col + 1] * u1 + K[1, col + 2] * u2
            y2 = K[2, col] * u0 + K[2, col + 1] * u1 + K[2, col + 2] * u2
        for r in range(m):
            row = rows[r]
            if row >= 3:
                Y_out[r, k] = 0.0
                for j in range(n):
                    B_out[r, k, j] = 0.0
                continue
            Y_out[r, k] = y0 if row == 0 else (y1 if row == 1 else y2)
            for j in range(n):
                if moves[k, j] == 0.0:
                    B_out[r, k, j] = 0.0
                    continue
                w0 = J6[3, vcols[j]]
                w1 = J6[4, vcols[j]]
                w2 = J6[5, vcols[j]]
                if row == 0:
                    value = w1 * y2 - w2 * y1
                elif row == 1:
                    value = w2 * y0 - w0 * y2
                else:
                    value = w0 * y1 - w1 * y0
                B_out[r, k, j] = moves[k, j] * value
    for r in range(m):
        s = x_out[r]
        for k in range(p):
            s -= Y_out[r, k] * phi0[k]
        c_out[r] = s
