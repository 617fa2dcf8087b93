r"""Mimic joints: joints that follow another one, ``q_mimic = multiplier * q_master + offset``.

A URDF ``<mimic joint="master" multiplier="m" offset="o"/>`` element makes a joint follow its
master (gripper fingers, linkages). :meth:`adaptkin.model.robot.Robot.from_urdf` loads URDFs
with Pinocchio's mimic support (``buildModelFromUrdf(..., mimic=True)``): a mimic joint is a
``JointModelMimic`` with no coordinate of its own (``nq = nv = 0``), so every configuration
``q`` fills it from its master, and Pinocchio's Jacobians fold its motion into the master's
column, ``J_master = sum_i m_i J_i`` over the master and the joints that mimic it. A log need not,
and a task cannot, name a mimic joint.

Pinocchio 4.1's ``computeFrameKinematicRegressor`` refuses models with mimic joints;
:func:`frame_kinematic_regressor` computes the same matrix from the placements after forward
kinematics: for each joint ``i`` supporting the frame ``f``, with ``M_i`` the placement of ``i``
in its parent joint ``P`` (``jointPlacements[i]``) and ``p_i = oMi[P] M_i``,

.. math::  K_{:, 6(i-1):6i} = \mathrm{Ad}({}^oM_f^{-1} p_i) \quad (\text{LOCAL}), \qquad
    \begin{bmatrix} R_{p_i} & -[t_f - t_{p_i}]_\times R_{p_i} \\ 0 & R_{p_i} \end{bmatrix}
    \quad (\text{LOCAL\_WORLD\_ALIGNED}),

the map from a right perturbation ``M_i Exp6(eps_i)`` to the frame's twist (zero for the joints
that do not support the frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument

__all__ = ["Mimic", "frame_kinematic_regressor", "has_mimic", "mimic_joints"]


@dataclass(frozen=True)
class Mimic:
    """One mimic relation ``q_joint = multiplier * q_master + offset`` [rad or m].

    Attributes:
        joint: The mimic joint's name.
        master: The joint it follows.
        multiplier: ``m`` (dimensionless).
        offset: ``o`` [rad or m].
        joint_id, master_id: Their Pinocchio joint indices.
    """

    joint: str
    master: str
    multiplier: float
    offset: float
    joint_id: int
    master_id: int


def has_mimic(model: pin.Model) -> bool:
    """Whether the model has a mimic joint."""
    return any(j.shortname() == "JointModelMimic" for j in model.joints)


def mimic_joints(model: pin.Model) -> dict[str, Mimic]:
    """Mimic joint name -> its relation, in model order (empty without mimic joints)."""
    result: dict[str, Mimic] = {}
    if not has_mimic(model):
        return result
    masters = dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))
    for jid, joint in enumerate(model.joints):
        if joint.shortname() != "JointModelMimic":
            continue
        inner = joint.extract()
        master = int(masters[jid])
        result[model.names[jid]] = Mimic(
            joint=model.names[jid],
            master=model.names[master],
            multiplier=float(inner.scaling),
            offset=float(inner.offset),
            joint_id=jid,
            master_id=master,
        )
    return result


def _adjoint(M: pin.SE3) -> np.ndarray:
    return np.asarray(M.action)


def frame_kinematic_regressor(
    model: pin.Model, data: pin.Data, frame_id: int, reference: pin.ReferenceFrame
) -> np.ndarray:
    """The frame kinematic regressor (6, 6 (njoints - 1)) after forward kinematics.

    Pinocchio's ``computeFrameKinematicRegressor`` when the model has no mimic joint; else the
    formula of the module docstring from ``data.oMi`` and ``data.oMf[frame_id]`` (which the
    caller has updated, e.g. by ``computeFrameJacobian`` and ``updateFramePlacement``).

    Raises:
        InvalidArgument: ``reference`` is neither ``LOCAL`` nor ``LOCAL_WORLD_ALIGNED``.
    """
    if not has_mimic(model):
        return pin.computeFrameKinematicRegressor(model, data, frame_id, reference)
    return _kinematic_regressor_formula(model, data, frame_id, reference)


def _kinematic_regressor_formula(
    model: pin.Model, data: pin.Data, frame_id: int, reference: pin.ReferenceFrame
) -> np.ndarray:
    """The formula of the module docstring (any model)."""
    if reference not in (pin.LOCAL, pin.LOCAL_WORLD_ALIGNED):
        raise InvalidArgument("reference", f"LOCAL or LOCAL_WORLD_ALIGNED, got {reference}")
    K = np.zeros((6, 6 * (model.njoints - 1)))
    oMf = data.oMf[frame_id]
    f_inverse = oMf.inverse()
    for i in model.supports[int(model.frames[frame_id].parentJoint)][1:]:
        i = int(i)
        placement = data.oMi[int(model.parents[i])] * model.jointPlacements[i]
        columns = slice(6 * (i - 1), 6 * i)
        if reference == pin.LOCAL:
            K[:, columns] = _adjoint(f_inverse * placement)
        else:  # world-aligned at the frame: [[R_p, -[t_f - t_p]x R_p], [0, R_p]]
            R = placement.rotation
            K[:3, columns][:, :3] = R
            K[:3, columns][:, 3:] = -pin.skew(oMf.translation - placement.translation) @ R
            K[3:, columns][:, 3:] = R
    return K
