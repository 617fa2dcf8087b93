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

For pose measurements ``R_k``, the measured body's axes are turned from the task frame's by a
constant rotation ``C`` (the mounting of a tracked body or a camera), carried by the origin
rotation of the fixed joint that ends the chain, ``R_f(w) = R_f(w_0) Exp(w_0)^{-1} Exp(w)``
when the task frame is that joint's child link. :func:`registered_tool` sets it to the
rotation minimising ``sum_k |R_k - R(q_k) C|_F^2`` over the current predictions ``R(q_k)``
(the chordal mean: ``C`` the rotation nearest ``sum_k R(q_k)^T R_k``, by SVD), so that
Gauss-Newton starts in its basin whatever the mounting angle.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from adaptkin.calibration.geometric_lm import predict
from adaptkin.model.geometric_model import GeometricModel

__all__ = ["nearest_rotation", "registered", "registered_tool", "registration"]


def registration(points_model: np.ndarray, points_measured: np.ndarray) -> pin.SE3:
    """The rigid transform ``T`` minimising ``sum |T p_model - p_measured|^2`` (Kabsch)."""
    a, b = points_model.mean(axis=0), points_measured.mean(axis=0)
    H = (points_model - a).T @ (points_measured - b)
    U, _, Vt = np.linalg.svd(H)
    rotation = _proper(Vt.T, U.T)
    return pin.SE3(rotation, b - rotation @ a)


def _proper(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``left diag(1, 1, det(left right)) right``: the rotation of two orthogonal factors of an
    SVD, their reflection removed."""
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(left @ right))])
    return left @ D @ right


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


def nearest_rotation(A: np.ndarray) -> np.ndarray:
    """The rotation nearest ``A`` (3, 3) in the Frobenius norm (SVD, determinant +1)."""
    U, _, Vt = np.linalg.svd(A)
    return _proper(U, Vt)


def registered_tool(
    geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, R: np.ndarray, tool: list[int]
) -> np.ndarray:
    """``theta`` with the origin rotation of the chain's last joint set by the chordal mean of
    the orientation errors (module docstring); unchanged unless that joint is fixed, ends the
    chain where the task frame is (its child link, or itself), and its three rotations are
    among ``tool``."""
    last = geometry.chain[-1]
    columns = {geometry.parameters[k].axis - 3: k for k in tool
               if geometry.parameters[k].owner == last.name}  # fmt: skip
    model = geometry.robot.model
    frame = model.frames[geometry.robot.frame_id(geometry.frame)]
    at_link = frame.placement.isApprox(model.frames[last.frame_id].placement, 1e-12)
    if last.moving or len(columns) != 3 or not at_link:
        return theta
    _, predicted, _ = predict(geometry, theta, q)
    C = nearest_rotation(np.einsum("kji,kjl->il", predicted, R))
    w0 = np.array([theta[columns[a]] for a in range(3)])
    w = pin.log3(pin.exp3(w0) @ C)
    theta = theta.copy()
    for a in range(3):
        theta[columns[a]] = w[a]
    return theta
