r"""Registration of the tracker frame, the start of the full-model fit.

A tracker measures points ``x_k`` in its own frame, which may be metres from the URDF root and
turned by any angle; Gauss-Newton on the base pose converges only from nearby. The rigid
transform ``T = (R, t)`` minimising

.. math::  \sum_k \| R\, p_k + t - x_k \|^2

over the model's predictions ``p_k`` (in the root frame) has a closed form (Kabsch): with the
centroids ``a``, ``b`` and ``H = \sum (p_k - a)(x_k - b)^T = U S V^T``,
``R = V \operatorname{diag}(1, 1, \det(V U^T)) U^T`` and ``t = b - R a``.
:func:`registered` writes it into the base parameters ``base.x..rz`` of a
:class:`~adaptkin.model.geometric_model.GeometricModel` (``t_b = t_b0 + d``,
``R_b = R_b0 Exp(w)``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from adaptkin.model.geometric_model import GeometricModel

__all__ = ["registered", "registration"]


def registration(points_model: np.ndarray, points_measured: np.ndarray) -> pin.SE3:
    """The rigid transform ``T`` minimising ``sum |T p_model - p_measured|^2`` (Kabsch)."""
    a, b = points_model.mean(axis=0), points_measured.mean(axis=0)
    H = (points_model - a).T @ (points_measured - b)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    rotation = Vt.T @ D @ U.T
    return pin.SE3(rotation, b - rotation @ a)


def registered(
    geometry: GeometricModel,
    theta: np.ndarray,
    q: np.ndarray,
    x: np.ndarray,
    base_tr: list[int],
    base_rot: list[int],
) -> np.ndarray:
    """``theta`` with its base part set by rigid registration of the predictions."""
    lin = geometry.linearize(theta)
    root_points = np.array([lin.evaluate(qk).x for qk in q])  # in the measurement frame at theta
    # undo the current base to get the root-frame points, then register them
    base = geometry.base_pose(theta)
    local = (root_points - base.translation) @ base.rotation
    T = registration(local, x)
    theta = theta.copy()
    w = pin.log3(geometry.base.rotation.T @ T.rotation)
    d = T.translation - geometry.base.translation
    for k in base_rot:
        theta[k] = w[geometry.parameters[k].axis - 3]
    for k in base_tr:
        theta[k] = d[geometry.parameters[k].axis]
    return theta
