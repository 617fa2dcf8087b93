r"""Gravity compliance of the full model's revolute joints: the gravity torques and the
deflected configuration (:mod:`adaptkin.model.geometric_model`, :mod:`adaptkin.model.
linearization`).

A joint ``j`` with compliance ``c_j`` [rad/Nm] turns by ``c_j tau_j(q)`` under gravity:

.. math::  q' = q + \sum_j c_j\, \tau_j(q; \theta)\, e_j,

``tau_j`` [Nm] the generalised gravity torque of joint ``j`` (Pinocchio's
``computeGeneralizedGravity``, gravity 9.81 m/s^2 along the URDF root's -z: the torque the
joint holds against gravity) at the measured configuration ``q``, on the *nominal* URDF's model
(its geometry and inertias), ``e_j`` the joint's coordinate (for a continuous joint, its
``(cos, sin)`` turned by the angle). For a joint whose link lags behind its encoder under load,
``c = -1/k`` with ``k`` its stiffness [Nm/rad].

``tau`` does not depend on ``theta``: the model stays exactly linear in ``c`` at any
geometry, the ``theta``-Jacobian is exact, and the directions the rigid geometry cannot tell
apart stay exactly dependent. The price is a convention: a compliance refers to the torques of
the URDF the calibration started from. Torques computed on the calibrated URDF instead differ
by the torque's change with the identified geometry, so the calibrated URDF with the same
compliances predicts the deflection to second order (``c`` times that change): on the TIAGo
sessions of docs/real-data.md up to 0.5 mm where a compliance of 30 mrad/Nm is fitted.
:class:`~adaptkin.model.geometric_model.GeometricModel` takes the model the torques come from
(``torques``) for that reason.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pinocchio as pin

__all__ = ["carried_mass", "deflect", "gravity_torques"]


def carried_mass(model: pin.Model) -> np.ndarray:
    """The mass [kg] below each joint (njoints,): Pinocchio's ``computeSubtreeMasses``. A joint
    with none has a zero gravity torque, and no compliance to identify."""
    data = model.createData()
    pin.computeSubtreeMasses(model, data)
    return np.array(data.mass)


def gravity_torques(
    model: pin.Model, q: np.ndarray, joints: Iterable[int], data: pin.Data | None = None
) -> np.ndarray:
    """``tau (K, n)`` [Nm]: the generalised gravity torque of the joints ``joints`` (Pinocchio
    indices) at the configurations ``q`` (K, nq); ``data`` the model's Data to work in (a new
    one by default: making one costs tens of microseconds, so a caller evaluating one
    configuration at a time keeps its own)."""
    data = model.createData() if data is None else data
    columns = [model.joints[j].idx_v for j in joints]
    tau = np.empty((len(q), len(columns)))
    for k, qk in enumerate(q):
        tau[k] = pin.computeGeneralizedGravity(model, data, qk)[columns]
    return tau


def deflect(
    model: pin.Model, q: np.ndarray, joints: Iterable[int], angles: np.ndarray
) -> np.ndarray:
    """``q`` (K, nq) with each of the joints ``joints`` (Pinocchio indices) turned by its
    column of ``angles`` (K, n) [rad]: added for a one-slot joint, ``(cos, sin)`` rotated for a
    continuous one."""
    out = np.array(q, dtype=float)
    for j, angle in zip(joints, angles.T, strict=True):
        slot, nq = model.joints[j].idx_q, model.joints[j].nq
        if nq == 1:
            out[:, slot] += angle
        else:
            c, s = np.cos(angle), np.sin(angle)
            cq, sq = q[:, slot], q[:, slot + 1]
            out[:, slot], out[:, slot + 1] = c * cq - s * sq, s * cq + c * sq
    return out
