r"""The full geometric model's Pinocchio pass for many configurations, compiled:
:func:`chain_passes_batch`, and the orientation residuals of many samples,
:func:`rotation_errors_batch`.

:meth:`adaptkin.model.geometric_model.Linearization.pinocchio_pass` asks Pinocchio, per
configuration, for the task frame's pose ``H = oMf`` and its kinematic regressor ``K``
(``LOCAL``); a batch fit over 10^4 samples spends most of its time in those Python calls. For a
chain of revolute, continuous and prismatic joints the same two follow from forward kinematics
along the chain (the recursion of :mod:`adaptkin._kernels.batch_kinematics`):

.. math::  P_j = {}^oM_{\mathrm{parent}(j)}\, M_j, \qquad {}^oM_j = P_j\, X_j(q_j), \qquad
    {}^oM_f = {}^oM_{j_f}\, F,

``M_j`` the joint's placement in its parent (``model.jointPlacements``), ``X_j`` its motion
(``exp([a_j] theta)`` or a translation ``a_j d``), ``F`` the frame's placement in its joint;
then block ``j`` of ``K`` (columns ``6 (j - 1)`` to ``6 j - 1``, Pinocchio's joint index ``j``)
is ``Ad(oMf^-1 P_j)``, the map from a right perturbation ``M_j Exp6(eps)`` to the frame's local
twist (:mod:`adaptkin.model.mimic` gives the same formula), and zero for joints off the chain.
:class:`adaptkin.model.geometric_model.Linearization` checks the result against Pinocchio at
construction and uses Pinocchio's own pass for any other chain.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import rotation_error


@njit(cache=True)
def axis_rotation(axis: np.ndarray, theta: float, X: np.ndarray) -> None:
    """``X = exp([a] theta)`` (3, 3) for the unit axis ``a`` (3,) [rad], by Rodrigues' formula
    ``I + sin(theta) [a]x + (1 - cos(theta)) [a]x^2``."""
    ax, ay, az = axis[0], axis[1], axis[2]
    sn, v = math.sin(theta), 1.0 - math.cos(theta)
    X[0, 0] = 1.0 - v * (ay * ay + az * az)
    X[0, 1] = -sn * az + v * ax * ay
    X[0, 2] = sn * ay + v * ax * az
    X[1, 0] = sn * az + v * ax * ay
    X[1, 1] = 1.0 - v * (ax * ax + az * az)
    X[1, 2] = -sn * ax + v * ay * az
    X[2, 0] = -sn * ay + v * ax * az
    X[2, 1] = sn * ax + v * ay * az
    X[2, 2] = 1.0 - v * (ax * ax + ay * ay)


@njit(cache=True)
def chain_forward(
    q: np.ndarray,
    iq: np.ndarray,
    nq: np.ndarray,
    kind: np.ndarray,
    parent: np.ndarray,
    axis: np.ndarray,
    R0: np.ndarray,
    t0: np.ndarray,
    PR: np.ndarray,
    Pt: np.ndarray,
    OR: np.ndarray,
    Ot: np.ndarray,
    X: np.ndarray,
) -> None:
    """Forward kinematics along the chain at one configuration ``q`` (nq,) (arguments as
    :func:`chain_passes_batch`'s): each chain joint's placement before its motion,
    ``P_j = oM_parent M0_j`` into ``PR`` (n, 3, 3), ``Pt`` (n, 3) [m], and after it, ``oM_j``
    into ``OR`` (n + 1, 3, 3), ``Ot`` (n + 1, 3) (slot 0 the root, ``j + 1`` chain joint
    ``j``); ``X`` (3, 3) is scratch."""
    for a in range(3):
        Ot[0, a] = 0.0
        for b in range(3):
            OR[0, a, b] = 1.0 if a == b else 0.0
    for j in range(iq.shape[0]):
        s = parent[j] + 1
        for a in range(3):
            value = Ot[s, a]
            for b in range(3):
                value += OR[s, a, b] * t0[j, b]
                total = 0.0
                for c in range(3):
                    total += OR[s, a, c] * R0[j, c, b]
                PR[j, a, b] = total
            Pt[j, a] = value
        theta = q[iq[j]] if nq[j] == 1 else math.atan2(q[iq[j] + 1], q[iq[j]])
        ax, ay, az = axis[j, 0], axis[j, 1], axis[j, 2]
        if kind[j] == 0:
            axis_rotation(axis[j], theta, X)
            for a in range(3):
                Ot[j + 1, a] = Pt[j, a]
                for b in range(3):
                    OR[j + 1, a, b] = (
                        PR[j, a, 0] * X[0, b] + PR[j, a, 1] * X[1, b] + PR[j, a, 2] * X[2, b]
                    )
        else:
            for a in range(3):
                Ot[j + 1, a] = Pt[j, a] + theta * (
                    PR[j, a, 0] * ax + PR[j, a, 1] * ay + PR[j, a, 2] * az
                )
                for b in range(3):
                    OR[j + 1, a, b] = PR[j, a, b]


@njit(cache=True)
def chain_passes_batch(
    q: np.ndarray,
    joint_id: np.ndarray,
    iq: np.ndarray,
    nq: np.ndarray,
    kind: np.ndarray,
    parent: np.ndarray,
    axis: np.ndarray,
    R0: np.ndarray,
    t0: np.ndarray,
    F_R: np.ndarray,
    F_t: np.ndarray,
    H_out: np.ndarray,
    K_out: np.ndarray,
) -> None:
    """``H_out`` (K, 4, 4) and ``K_out`` (K, 6, 6 (njoints - 1)) at configurations ``q``.

    Args:
        q: Full configurations (K, nq).
        joint_id: Pinocchio index of each chain joint, root first (n,).
        iq, nq: Its first coordinate in ``q`` and its number of coordinates (1; 2 for a
            continuous joint's ``(cos, sin)``).
        kind: 0 revolute or continuous, 1 prismatic (n,).
        parent: Chain position of its parent joint, -1 for the root (n,).
        axis: Its axis in its own frame (n, 3).
        R0, t0: Its placement in the parent joint (n, 3, 3), (n, 3) [m].
        F_R, F_t: The frame's placement in the last chain joint (3, 3), (3,) [m].
    """
    n = joint_id.shape[0]
    PR = np.empty((n, 3, 3))  # P_j, the placement before the joint's motion
    Pt = np.empty((n, 3))
    OR = np.empty((n + 1, 3, 3))  # oM_j after it; slot 0 the root, j + 1 chain joint j
    Ot = np.empty((n + 1, 3))
    X = np.empty((3, 3))
    Rr = np.empty((3, 3))
    d = np.empty(3)
    for k in range(q.shape[0]):
        chain_forward(q[k], iq, nq, kind, parent, axis, R0, t0, PR, Pt, OR, Ot, X)
        H = H_out[k]
        for a in range(3):
            value = Ot[n, a]
            for b in range(3):
                value += OR[n, a, b] * F_t[b]
                H[a, b] = (
                    OR[n, a, 0] * F_R[0, b] + OR[n, a, 1] * F_R[1, b] + OR[n, a, 2] * F_R[2, b]
                )
            H[a, 3] = value
            H[3, a] = 0.0
        H[3, 3] = 1.0
        Kk = K_out[k]
        Kk[:, :] = 0.0
        for j in range(n):
            # oMf^-1 P_j = (Rf^T R_P, Rf^T (t_P - t_f)); Ad(R, t) = [[R, [t]x R], [0, R]]
            for a in range(3):
                d[a] = (
                    H[0, a] * (Pt[j, 0] - H[0, 3])
                    + H[1, a] * (Pt[j, 1] - H[1, 3])
                    + H[2, a] * (Pt[j, 2] - H[2, 3])
                )
                for b in range(3):
                    Rr[a, b] = H[0, a] * PR[j, 0, b] + H[1, a] * PR[j, 1, b] + H[2, a] * PR[j, 2, b]
            col = 6 * (joint_id[j] - 1)
            for a in range(3):
                for b in range(3):
                    Kk[a, col + b] = Rr[a, b]
                    Kk[3 + a, col + 3 + b] = Rr[a, b]
            for b in range(3):  # [d]x Rr, column b
                r0, r1, r2 = Rr[0, b], Rr[1, b], Rr[2, b]
                Kk[0, col + 3 + b] = d[1] * r2 - d[2] * r1
                Kk[1, col + 3 + b] = d[2] * r0 - d[0] * r2
                Kk[2, col + 3 + b] = d[0] * r1 - d[1] * r0


@njit(cache=True)
def rotation_errors_batch(R_a: np.ndarray, R_b: np.ndarray, out: np.ndarray) -> None:
    """``out[k] = log3(R_a[k] R_b[k]^T)`` (K, 3) [rad]
    (:func:`adaptkin._kernels.linalg.rotation_error` per sample)."""
    M = np.empty((3, 3))
    for k in range(R_a.shape[0]):
        rotation_error(R_a[k], R_b[k], M, out[k])


@njit(cache=True)
def chain_placement_rotations(
    q: np.ndarray,
    iq: np.ndarray,
    nq: np.ndarray,
    kind: np.ndarray,
    parent: np.ndarray,
    axis: np.ndarray,
    R0: np.ndarray,
    t0: np.ndarray,
    column: np.ndarray,
    K: np.ndarray,
) -> None:
    """``K[:3, column[j] : column[j] + 3] = R_{P_j}`` at one configuration ``q`` (nq,): the
    world rotation of chain joint ``j``'s placement before its motion, ``oR_parent R0_j`` (the
    recursion of :func:`chain_forward`, as :func:`chain_passes_batch`), for the joints with
    ``column[j] >= 0``; the translation blocks of the ``LOCAL_WORLD_ALIGNED`` kinematic
    regressor that :mod:`adaptkin._kernels.regressor` reads
    (:class:`adaptkin.model.regressor.KinematicRegressor` on models with mimic joints)."""
    n = iq.shape[0]
    PR = np.empty((n, 3, 3))
    Pt = np.empty((n, 3))
    OR = np.empty((n + 1, 3, 3))
    Ot = np.empty((n + 1, 3))
    X = np.empty((3, 3))
    chain_forward(q, iq, nq, kind, parent, axis, R0, t0, PR, Pt, OR, Ot, X)
    for j in range(n):
        col = column[j]
        if col >= 0:
            for a in range(3):
                for b in range(3):
                    K[a, col + b] = PR[j, a, b]
