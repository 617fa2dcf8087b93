r"""Control law (6) and the tracking error (4) as plain functions of arrays: their definitions.

The controller (:mod:`adaptkin.control.controller`) runs these equations compiled
(:mod:`adaptkin._kernels.control`, :mod:`adaptkin._kernels.step`); a test holds the kernels to
these functions. ``Jhat`` of eq. (7) and ``W = B tau`` are
:meth:`adaptkin.model.regressor.Kinematics.jacobian` and :meth:`~adaptkin.model.regressor.
Kinematics.W`.

* :func:`damped_solve`: law (6)'s ``Jhat tau = xd_dot + K_e e``, damped near singularities;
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


def orientation_error(rotation: np.ndarray, rotation_desired: np.ndarray) -> np.ndarray:
    r"""Minimal orientation error in the world frame, (3,) [rad].

    .. math::  e_R = \log_3(R_d R^T)

    the rotation vector that carries the measured orientation ``R`` (frame to world) onto the
    desired ``R_d``, expressed in world axes. For small errors
    ``d/dt e_R = omega_d - omega`` with ``omega`` the world angular velocity, i.e. the angular
    rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian, so law (6) applies row by row.
    """
    return pin.log3(np.asarray(rotation_desired) @ np.asarray(rotation).T)
