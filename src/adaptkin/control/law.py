r"""Control law (6) and the tracking error (4) as plain functions of arrays: their definitions.

The controller (:mod:`adaptkin.control.controller`) runs these equations compiled
(:mod:`adaptkin._kernels.control`, :mod:`adaptkin._kernels.step`); a test holds the kernels to
these functions. ``Jhat`` of eq. (7) and ``W = B tau`` are
:meth:`adaptkin.model.regressor.Kinematics.jacobian` and :meth:`~adaptkin.model.regressor.
Kinematics.W`.

* :func:`damped_solve`: law (6)'s ``Jhat tau = xd_dot + K_e e``, damped near singularities;
* :func:`redundant_solve`: law (6) on a redundant task (more joints than task axes), the damped
  pseudo-inverse ``J^+ = J^T (J J^T + lambda^2 I)^-1`` plus the null-space motion
  ``(I - J^+ J) z``;
* :func:`null_space_reference`: the joint velocity ``z`` that follows a joint reference;
* :func:`orientation_error`: the orientation rows of the tracking error (4),
  ``e_R = log3(R_d R^T)`` [rad].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv, dgesvd


def damped_solve(
    J: np.ndarray, rhs: np.ndarray, threshold: float, max_damping: float
) -> tuple[np.ndarray, float]:
    """Solve ``J tau = rhs``, damped near singularities.

    Exact inverse while ``sigma_min(J) >= threshold``; below it, damped least squares
    ``tau = J^T (J J^T + lambda^2 I)^-1 rhs`` with
    ``lambda^2 = (1 - (sigma_min / threshold)^2) max_damping^2`` (Nakamura & Hanafusa).

    Returns:
        ``(tau, sigma_min)``.
    """
    # LAPACK directly (dgesvd, dgesv): the same factorisations as numpy's, without its overhead
    _, singular_values, _, info = dgesvd(J, compute_uv=0)
    sigma_min = (
        float(singular_values[-1])
        if info == 0
        else float(np.linalg.svd(J, compute_uv=False)[-1])  # pragma: no cover
    )
    if sigma_min >= threshold:
        _, _, tau, info = dgesv(J, rhs)
        return (tau if info == 0 else np.linalg.solve(J, rhs)), sigma_min
    damping2 = (1.0 - (sigma_min / threshold) ** 2) * max_damping**2
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping2 * np.eye(m), rhs), sigma_min


def redundant_solve(
    J: np.ndarray, rhs: np.ndarray, z: np.ndarray, threshold: float, max_damping: float
) -> tuple[np.ndarray, float]:
    r"""Law (6) on a redundant task (``J`` is m x n, m < n), with a null-space motion.

    .. math::

        \tau = J^+ \mathrm{rhs} + (I - J^+ J) z = z + J^+ (\mathrm{rhs} - J z),
        \qquad J^+ = J^T (J J^T + \lambda^2 I)^{-1}

    with the damping of :func:`damped_solve`: ``lambda = 0`` (the exact minimum-norm
    pseudo-inverse) while ``sigma_min(J) >= threshold``, else
    ``lambda^2 = (1 - (sigma_min / threshold)^2) max_damping^2`` (Nakamura & Hanafusa 1986).
    ``z`` (n,) [rad/s] is the joint velocity asked of the null space (Siciliano & Slotine 1991,
    a secondary task): with ``lambda = 0`` the task rows see ``J tau = rhs`` whatever ``z``.

    Returns:
        ``(tau, sigma_min)``, ``sigma_min = sqrt(lambda_min(J J^T))``.
    """
    J, rhs, z = np.asarray(J, float), np.asarray(rhs, float), np.asarray(z, float)
    JJt = J @ J.T
    sigma_min = float(np.sqrt(max(np.linalg.eigvalsh(JJt)[0], 0.0)))
    damping2 = 0.0
    if sigma_min < threshold:
        damping2 = (1.0 - (sigma_min / threshold) ** 2) * max_damping**2
    y = np.linalg.solve(JJt + damping2 * np.eye(J.shape[0]), rhs - J @ z)
    return z + J.T @ y, sigma_min


def null_space_reference(
    q: np.ndarray, q_reference: np.ndarray, qdot_reference: np.ndarray, gain: float
) -> np.ndarray:
    r"""The null-space velocity that follows a joint reference, ``z = qdot_r + K_n (q_r - q)``.

    Args:
        q: Active joints' positions (n,) [rad].
        q_reference, qdot_reference: The joint reference (n,) [rad], [rad/s] (e.g. the joint
            excitation the desired task trajectory is mapped from).
        gain: ``K_n`` [1/s].
    """
    return np.asarray(qdot_reference, float) + gain * (
        np.asarray(q_reference, float) - np.asarray(q, float)
    )


def orientation_error(rotation: np.ndarray, rotation_desired: np.ndarray) -> np.ndarray:
    r"""Minimal orientation error in the world frame, (3,) [rad].

    .. math::  e_R = \log_3(R_d R^T)

    the rotation vector that carries the measured orientation ``R`` (frame to world) onto the
    desired ``R_d``, expressed in world axes. For small errors
    ``d/dt e_R = omega_d - omega`` with ``omega`` the world angular velocity, i.e. the angular
    rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian, so law (6) applies row by row.
    """
    return pin.log3(np.asarray(rotation_desired) @ np.asarray(rotation).T)
