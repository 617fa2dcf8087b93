r"""The full geometric model's prediction and Jacobians at one configuration:
:func:`measurement_eval`.

The equations are those of :mod:`adaptkin.model.geometric_model` (whose
:meth:`~adaptkin.model.geometric_model.Linearization.evaluate` calls this kernel); a finite-
difference test holds the result to the model.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class LinearizationMaps(NamedTuple):
    """The constants of :func:`measurement_eval` at one linearisation
    (:class:`adaptkin.model.geometric_model.Linearization`): ``xi = K A + C`` with ``A`` in
    sparse form (one 6-row block per column: its index ``A_host`` and values ``A_block``), the
    base pose, the marker, the ``[column, axis]`` tables of marker, base translation and base
    rotation parameters and the base rotation's right Jacobian."""

    A_host: np.ndarray
    A_block: np.ndarray
    C: np.ndarray
    base_R: np.ndarray
    base_t: np.ndarray
    marker: np.ndarray
    marker_columns: np.ndarray
    base_t_columns: np.ndarray
    base_w_columns: np.ndarray
    Jr_base: np.ndarray


@njit(cache=True)
def measurement_eval(
    J6: np.ndarray,
    K: np.ndarray,
    H: np.ndarray,
    A_host: np.ndarray,
    A_block: np.ndarray,
    C: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    marker: np.ndarray,
    marker_columns: np.ndarray,
    base_t_columns: np.ndarray,
    base_w_columns: np.ndarray,
    Jr_base: np.ndarray,
    x_out: np.ndarray,
    R_out: np.ndarray,
    Y_out: np.ndarray,
    J_out: np.ndarray,
    xi: np.ndarray,
) -> None:
    """``x``, ``R``, ``Y`` (6, p) and ``J`` (6, nv) from one Pinocchio pass.

    Args:
        J6: Frame Jacobian (6, nv), ``LOCAL_WORLD_ALIGNED``.
        K: Frame kinematic regressor (6, 6 (njoints - 1)), ``LOCAL``.
        H: Frame pose (4, 4) in the URDF root.
        A_host, A_block, C: ``xi = K A + C`` (6, p), the frame's local twist per parameter,
            with ``A`` sparse: column ``c`` has one non-zero block, rows ``6 h .. 6 h + 5`` of
            joint block ``h = A_host[c]`` (-1: none), holding ``A_block[c]`` (6,).
        R_b, t_b: Base pose (root -> measurement frame).
        marker: Marker in the frame (3,) [m].
        marker_columns: ``[column, axis]`` rows (k, 2) of the marker parameters.
        base_t_columns, base_w_columns: Likewise for base translations and rotations (axes
            0-2).
        Jr_base: Right Jacobian of SO(3) at the base rotation parameters (3, 3).
        x_out, R_out, Y_out, J_out: Outputs; ``xi`` (6, p) scratch.
    """
    p = C.shape[1]
    for c in range(p):
        h = A_host[c]
        for r in range(6):
            s = C[r, c]
            if h >= 0:
                base = 6 * h
                for k in range(6):
                    s += K[r, base + k] * A_block[c, k]
            xi[r, c] = s
    # R_f m, the point in the root, and R_b R_f
    Rm = np.empty(3)
    point = np.empty(3)
    RbRf = np.empty((3, 3))
    for a in range(3):
        Rm[a] = H[a, 0] * marker[0] + H[a, 1] * marker[1] + H[a, 2] * marker[2]
        point[a] = H[a, 3] + Rm[a]
    for a in range(3):
        x_out[a] = t_b[a] + R_b[a, 0] * point[0] + R_b[a, 1] * point[1] + R_b[a, 2] * point[2]
        for c in range(3):
            RbRf[a, c] = R_b[a, 0] * H[0, c] + R_b[a, 1] * H[1, c] + R_b[a, 2] * H[2, c]
            R_out[a, c] = RbRf[a, c]
    # Y: R_b R_f (xi_v - [m]x xi_w) on the position rows, R_b R_f xi_w on the orientation rows
    m0, m1, m2 = marker[0], marker[1], marker[2]
    for c in range(p):
        w0, w1, w2 = xi[3, c], xi[4, c], xi[5, c]
        v0 = xi[0, c] - (m1 * w2 - m2 * w1)
        v1 = xi[1, c] - (m2 * w0 - m0 * w2)
        v2 = xi[2, c] - (m0 * w1 - m1 * w0)
        for a in range(3):
            Y_out[a, c] = RbRf[a, 0] * v0 + RbRf[a, 1] * v1 + RbRf[a, 2] * v2
            Y_out[3 + a, c] = RbRf[a, 0] * w0 + RbRf[a, 1] * w1 + RbRf[a, 2] * w2
    for j in range(marker_columns.shape[0]):
        c, axis = marker_columns[j, 0], marker_columns[j, 1]
        for a in range(3):
            Y_out[a, c] = RbRf[a, axis]
            Y_out[3 + a, c] = 0.0
    for j in range(base_t_columns.shape[0]):
        c, axis = base_t_columns[j, 0], base_t_columns[j, 1]
        for a in range(6):
            Y_out[a, c] = 0.0
        Y_out[axis, c] = 1.0
    if base_w_columns.shape[0] > 0:
        # world point in the measurement frame minus t_b: R_b p
        Rp = np.empty(3)
        for a in range(3):
            Rp[a] = x_out[a] - t_b[a]
        for j in range(base_w_columns.shape[0]):
            c, axis = base_w_columns[j, 0], base_w_columns[j, 1]
            u = np.empty(3)  # R_b J_r[:, axis]
            for a in range(3):
                u[a] = (
                    R_b[a, 0] * Jr_base[0, axis]
                    + R_b[a, 1] * Jr_base[1, axis]
                    + (R_b[a, 2] * Jr_base[2, axis])
                )
            # -[R_b p]x u = u x (R_b p)
            Y_out[0, c] = u[1] * Rp[2] - u[2] * Rp[1]
            Y_out[1, c] = u[2] * Rp[0] - u[0] * Rp[2]
            Y_out[2, c] = u[0] * Rp[1] - u[1] * Rp[0]
            for a in range(3):
                Y_out[3 + a, c] = u[a]
    # J: R_b (J_v - [R_f m]x J_w) and R_b J_w
    nv = J6.shape[1]
    for j in range(nv):
        w0, w1, w2 = J6[3, j], J6[4, j], J6[5, j]
        v0 = J6[0, j] - (Rm[1] * w2 - Rm[2] * w1)
        v1 = J6[1, j] - (Rm[2] * w0 - Rm[0] * w2)
        v2 = J6[2, j] - (Rm[0] * w1 - Rm[1] * w0)
        for a in range(3):
            J_out[a, j] = R_b[a, 0] * v0 + R_b[a, 1] * v1 + R_b[a, 2] * v2
            J_out[3 + a, j] = R_b[a, 0] * w0 + R_b[a, 1] * w1 + R_b[a, 2] * w2


@njit(cache=True)
def measurement_batch(
    J6s: np.ndarray,
    Ks: np.ndarray,
    Hs: np.ndarray,
    A_host: np.ndarray,
    A_block: np.ndarray,
    C: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    marker: np.ndarray,
    marker_columns: np.ndarray,
    base_t_columns: np.ndarray,
    base_w_columns: np.ndarray,
    Jr_base: np.ndarray,
    x_out: np.ndarray,
    R_out: np.ndarray,
    Y_out: np.ndarray,
) -> None:
    """:func:`measurement_eval` for ``K`` configurations' Pinocchio passes (``J6s[k]``,
    ``Ks[k]``, ``Hs[k]``): ``x_out`` (K, 3), ``R_out`` (K, 3, 3), ``Y_out`` (K, 6, p); the
    ``q``-Jacobians are not kept."""
    p = C.shape[1]
    xi = np.empty((6, p))
    J = np.empty((6, J6s.shape[2]))
    for k in range(J6s.shape[0]):
        measurement_eval(
            J6s[k], Ks[k], Hs[k], A_host, A_block, C, R_b, t_b, marker, marker_columns,
            base_t_columns, base_w_columns, Jr_base, x_out[k], R_out[k], Y_out[k], J, xi,
        )  # fmt: skip


@njit(cache=True)
def through_deflection(J6, dtau, v, c, scratch) -> None:  # type: ignore[no-untyped-def]
    """``J6 <- J6 (I + C dtau_g/dq)`` in place: the frame Jacobian (6, nv) at the deflected
    configuration ``q' = q + C tau_g(q)`` made the Jacobian with respect to the measured
    joints; ``dtau`` (nv, nv) is ``dtau_g/dq`` [Nm/rad] at ``q``, ``v`` (n_c,) the deflecting
    joints' velocity columns, ``c`` (n_c,) their compliances [rad/Nm], ``scratch`` (n_c,)
    room for one row."""
    n_c, nv = v.shape[0], J6.shape[1]
    for r in range(J6.shape[0]):
        for j in range(n_c):
            scratch[j] = J6[r, v[j]] * c[j]
        for k in range(nv):
            total = 0.0
            for j in range(n_c):
                total += scratch[j] * dtau[v[j], k]
            J6[r, k] += total


@njit(cache=True)
def deflect_one(q, g, v, slots, widths, c, comp_of, q_d, scales) -> None:  # type: ignore[no-untyped-def]
    """One configuration deflected by the compliances: ``q_d = q``, then each deflecting
    joint ``j`` turned by ``a = c[j] g[v[j]]`` (``g`` the generalised gravity torques [Nm],
    ``v`` the joints' velocity columns, ``c`` their compliances [rad/Nm]): added at
    ``slots[j]`` for a one-slot joint (``widths[j] == 1``), its ``(cos, sin)`` rotated for a
    continuous one (``widths[j] == 2``), as :func:`adaptkin.model.compliance.deflect`; and
    ``scales[k] = g[v[comp_of[k]]]``, the torques of the estimated compliances."""
    q_d[:] = q
    for j in range(v.shape[0]):
        a, s = c[j] * g[v[j]], slots[j]
        if widths[j] == 1:
            q_d[s] += a
        else:
            ca, sa = math.cos(a), math.sin(a)
            q_d[s] = ca * q[s] - sa * q[s + 1]
            q_d[s + 1] = sa * q[s] + ca * q[s + 1]
    for k in range(comp_of.shape[0]):
        scales[k] = g[v[comp_of[k]]]
