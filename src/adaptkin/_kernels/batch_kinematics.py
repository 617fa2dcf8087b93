r"""The compiled twin of :class:`adaptkin.model.batch_regressor.BatchRegressor`'s numpy
evaluation: :func:`chain_regressor_batch`.

Per sample ``k`` and chain joint ``j`` (in chain order, ``parent[j]`` its parent's position in
the chain, -1 for the root): ``R_j = R_parent R0_j exp([a_j] theta)`` (revolute,
``kind[j] = 0``; ``theta = q[iq]`` or ``atan2(q[iq + 1], q[iq])`` when ``nq[j] = 2``) or
``R_j = R_parent R0_j`` (prismatic, ``kind[j] = 1``), ``p_j = p_parent + R_parent (t0_j +
R0_j a_j d)``; then ``x = p_f + R_f t_F`` on the task rows, ``Y[r, k] = (R_{P_k} u_k)_{a_r}``
and ``c = x - Y phi_0``. The equations are those of :mod:`adaptkin.model.batch_regressor`; a test
holds this kernel to its numpy definition.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .chain_passes import axis_rotation


@njit(cache=True)
def chain_regressor_batch(
    q: np.ndarray,
    iq: np.ndarray,
    nq: np.ndarray,
    kind: np.ndarray,
    parent: np.ndarray,
    axis: np.ndarray,
    R0: np.ndarray,
    t0: np.ndarray,
    frame_R_t: np.ndarray,
    param_joint: np.ndarray,
    u: np.ndarray,
    rows: np.ndarray,
    axes: np.ndarray,
    phi0: np.ndarray,
    x_out: np.ndarray,
    Y_out: np.ndarray,
    c_out: np.ndarray,
) -> None:
    """Write ``x`` (K, m), ``Y`` (K, m, p), ``c`` (K, m) (module docstring). ``frame_R_t`` is
    the frame's translation in its joint (3,); ``param_joint[k]`` the chain position of
    parameter ``k``'s parent joint (-1: the root)."""
    K = q.shape[0]
    n = iq.shape[0]
    p = u.shape[0]
    m = x_out.shape[1]
    R = np.empty((n + 1, 3, 3))  # slot 0: the root; slot j + 1: chain joint j
    P = np.empty((n + 1, 3))
    Rl = np.empty((3, 3))
    E = np.empty((3, 3))
    for k in range(K):
        for a in range(3):
            P[0, a] = 0.0
            for b in range(3):
                R[0, a, b] = 1.0 if a == b else 0.0
        for j in range(n):
            s = parent[j] + 1
            if nq[j] == 1:
                theta = q[k, iq[j]]
            else:
                theta = math.atan2(q[k, iq[j] + 1], q[k, iq[j]])
            ax, ay, az = axis[j, 0], axis[j, 1], axis[j, 2]
            if kind[j] == 0:
                axis_rotation(axis[j], theta, E)  # Rodrigues: I + sin [a] + (1 - cos) [a]^2
                for a in range(3):
                    r0, r1, r2 = R0[j, a, 0], R0[j, a, 1], R0[j, a, 2]
                    for b in range(3):
                        Rl[a, b] = r0 * E[0, b] + r1 * E[1, b] + r2 * E[2, b]
                o0, o1, o2 = t0[j, 0], t0[j, 1], t0[j, 2]
            else:
                for a in range(3):
                    for b in range(3):
                        Rl[a, b] = R0[j, a, b]
                o0 = t0[j, 0] + theta * (R0[j, 0, 0] * ax + R0[j, 0, 1] * ay + R0[j, 0, 2] * az)
                o1 = t0[j, 1] + theta * (R0[j, 1, 0] * ax + R0[j, 1, 1] * ay + R0[j, 1, 2] * az)
                o2 = t0[j, 2] + theta * (R0[j, 2, 0] * ax + R0[j, 2, 1] * ay + R0[j, 2, 2] * az)
            for a in range(3):
                pa, pb, pc = R[s, a, 0], R[s, a, 1], R[s, a, 2]
                P[j + 1, a] = P[s, a] + pa * o0 + pb * o1 + pc * o2
                for b in range(3):
                    R[j + 1, a, b] = pa * Rl[0, b] + pb * Rl[1, b] + pc * Rl[2, b]
        f0, f1, f2 = frame_R_t[0], frame_R_t[1], frame_R_t[2]
        for r in range(m):
            x_out[k, r] = 0.0
            c_out[k, r] = 0.0
            for col in range(p):
                Y_out[k, r, col] = 0.0
        for i in range(rows.shape[0]):
            r, a = rows[i], axes[i]
            x_out[k, r] = P[n, a] + R[n, a, 0] * f0 + R[n, a, 1] * f1 + R[n, a, 2] * f2
            total = x_out[k, r]
            for col in range(p):
                s = param_joint[col] + 1
                value = R[s, a, 0] * u[col, 0] + R[s, a, 1] * u[col, 1] + R[s, a, 2] * u[col, 2]
                Y_out[k, r, col] = value
                total -= value * phi0[col]
            c_out[k, r] = total
