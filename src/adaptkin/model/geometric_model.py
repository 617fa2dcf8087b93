r"""The full geometric model: what a tracker measures, as a function of ``q`` and ``theta``.

For a parameter vector ``theta`` (:mod:`adaptkin.model.geometry_parameters`: changes of joint
origins, joint zero offsets, the base pose and the marker, zero at the nominal URDF), the
measured point in the measurement frame and, for pose tasks, its orientation are

.. math::  x(q; \theta) = R_b\,(\,{}^oM_f(q; \theta)\, m) + t_b, \qquad
    R(q; \theta) = R_b\, R_f(q; \theta),

with ``oMf`` the task frame's pose in the URDF root, from Pinocchio on the URDF whose origins
carry ``theta`` (:meth:`GeometricModel.robot_at`; offsets folded into the origins, so that
``FK(q; theta) = FK(q + offset)``).

Jacobian with respect to ``theta`` (:class:`Linearization`), at a linearisation point
``theta_L``: a change of the origin ``O_k`` of chain joint ``k`` is a right perturbation
``O_k Exp6(eps_k)``, ``eps_k = E_k dtheta_k`` in the joint frame:

* translation ``d``: ``eps = (R_k'^T dd, 0)`` with ``R_k'`` the origin's rotation at ``theta_L``;
* rotation ``w``: ``eps = Ad(X^-1) (0, J_r(w_L) dw)``, ``J_r`` the right Jacobian of SO(3)
  and ``X`` the folded offset (a rotation or translation along the axis);
* offset: ``eps = (0, a do)`` (revolute) or ``(a do, 0)`` (prismatic), ``a`` the joint axis.

Pinocchio merges fixed joints into their parent joint, so ``eps_k`` reaches the task frame ``F``
through the first moving joint ``c`` at or below ``k`` on the chain: its placement is
``M_c = P_k M_rest`` (``P_k`` the placement of ``k``'s frame, both relative to the parent joint),
so ``M_c Exp6(Ad(M_rest^-1) eps_k)``, and ``computeFrameKinematicRegressor`` (``LOCAL``) maps a
right perturbation of ``M_c`` to the local twist ``xi`` of ``F``. Below the last moving joint,
``F = P_k M_rest'`` and ``xi = Ad(M_rest'^-1) eps_k`` directly. Then, with ``p = oMf m``,

.. math::  \delta x = R_b R_f (\xi_v - [m]_\times \xi_\omega) + R_b R_f\,\delta m + \delta t_b
    - R_b [p]_\times J_r(w_b)\,\delta w_b, \qquad
    \delta\phi_R = R_b R_f \xi_\omega + R_b J_r(w_b)\,\delta w_b ,

``delta phi_R`` the orientation change as a rotation vector in the measurement frame (the
residual ``log3(R_measured R^T)``). Units: [m/m], [m/rad]; rows x, y, z, rx, ry, rz.

Gravity compliance (``<joint>.compliance``, revolute joints; nominal values, e.g. a
``frames.json``'s, plus the selected changes; :mod:`adaptkin.model.compliance`): the model is
evaluated at the deflected configuration ``q' = q + sum_j c_j tau_j(q) e_j``, ``tau`` the
nominal URDF's gravity torques at the measured ``q`` (independent of ``theta``), so
``x(q; theta) = x_geom(q'; theta)``, and the column of ``c_j`` is joint ``j``'s offset column at
``q'`` times ``tau_j`` [m/(rad/Nm)], exactly. The ``q``-Jacobian is the geometric model's at
``q'``: it leaves out ``c d tau/dq``, a relative change of order ``c k`` below 1e-2 for any
stiffness a compliance can be identified at.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin
from lxml import etree

from adaptkin.exceptions import InvalidArgument, URDFError
from adaptkin.model.chain_passes import JointMotion, joint_motion
from adaptkin.model.compliance import carried_mass, deflect, gravity_torques
from adaptkin.model.geometry_parameters import (
    ChainJoint,
    GeometryParameter,
    ParameterVector,
    chain_joints,
    select_parameters,
)
from adaptkin.model.linearization import Linearization, LinearizationMaps, Measurement
from adaptkin.model.robot import Robot

__all__ = ["GeometricModel", "Linearization", "LinearizationMaps", "Measurement"]


class GeometricModel(ParameterVector):
    """A URDF arm measured by a tracker, with the selected geometric parameters.

    Args:
        robot: The nominal robot (loaded from a URDF file, whose origins are edited).
        frame: Task frame (URDF link or fixed joint), the frame that carries the marker.
        patterns: Parameter names or globs (:mod:`adaptkin.model.geometry_parameters`).
        base: Nominal pose of the URDF root in the measurement frame (default identity).
        marker: Nominal marker position in the task frame (3,) [m] (default its origin).
        compliance: Nominal gravity compliances [rad/Nm] by revolute chain joint (default
            none; a ``frames.json``'s): the model deflects those joints even when their
            ``.compliance`` is not selected, and a selected one is a change from it.
        torques: The robot whose gravity torques deflect the joints (default ``robot``: the
            nominal URDF; :mod:`adaptkin.model.compliance`): a calibrated URDF's compliances
            refer to the torques of the URDF it was calibrated from, so pass that one to
            reproduce the calibration exactly.

    Raises:
        URDFError: The robot has no URDF file to edit.
        ParameterNotFound, InvalidArgument: A pattern matches nothing or does not apply (a
            compliance of a joint that carries no mass); a nominal compliance of a joint that
            is not a revolute chain joint, or not finite.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        patterns: str | Iterable[str],
        base: pin.SE3 | None = None,
        marker: Sequence[float] | np.ndarray | None = None,
        compliance: Mapping[str, float] | None = None,
        torques: Robot | None = None,
    ) -> None:
        if robot.urdf_path is None:
            raise URDFError("the full geometric model edits the URDF: load the robot from a file")
        self.robot, self.frame = robot, frame
        self.frame_id = robot.frame_id(frame)
        self.parameters: list[GeometryParameter] = select_parameters(robot, frame, patterns)
        self.names = [p.name for p in self.parameters]
        self.base = pin.SE3.Identity() if base is None else base.copy()
        self.marker = np.zeros(3) if marker is None else np.array(marker, dtype=float)
        if self.marker.shape != (3,) or not np.all(np.isfinite(self.marker)):
            raise InvalidArgument("marker", f"need 3 finite values [m], got {marker!r}")
        self.chain: list[ChainJoint] = chain_joints(robot, frame)
        model = robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        # every frame relative to its parent frame; a chain joint's entry is its URDF origin
        self._locals = _frame_locals(model)
        self._origins = {joint.name: self._locals[joint.frame_id] for joint in self.chain}
        self._frame_of = {joint.name: joint.frame_id for joint in self.chain}
        self._axes: dict[str, np.ndarray] = {}
        for joint in self.chain:
            if joint.moving:
                S = np.asarray(data.joints[joint.joint_id].S).reshape(6)
                self._axes[joint.name] = S[:3] if joint.kind == "prismatic" else S[3:]
        self._tree = etree.parse(str(robot.urdf_path))
        self._motions: dict[int, JointMotion | None] | None = None
        self._columns = {
            owner: [k for k, p in enumerate(self.parameters)
                    if p.owner == owner and p.kind != "compliance"]
            for owner in {p.owner for p in self.parameters}
        }  # fmt: skip
        self.nominal_compliance = self._nominal_compliance(compliance or {})
        column_of = {p.owner: k for k, p in enumerate(self.parameters) if p.kind == "compliance"}
        #: ``(joint, Pinocchio index, column or None, nominal [rad/Nm])`` of every joint the
        #: model deflects under gravity (a selected compliance or a nominal one), chain order.
        self.deflecting = [
            (j.name, j.joint_id, column_of.get(j.name), self.nominal_compliance.get(j.name, 0.0))
            for j in self.chain if j.name in column_of or j.name in self.nominal_compliance
        ]  # fmt: skip
        #: The robot whose gravity torques deflect the joints.
        self.torques = robot if torques is None else torques
        self._torques: tuple[bytes, np.ndarray] | None = None
        self._torque_data: pin.Data | None = None
        masses = carried_mass(self.torques.model)
        for name, joint_id, column, _ in self.deflecting:
            if masses[joint_id] <= 0.0:
                raise InvalidArgument(
                    "patterns" if column is not None else "compliance",
                    f"{name}.compliance: the URDF gives the links below {name!r} no mass, so "
                    "its gravity torque is zero; a compliance needs the links' <inertial> "
                    "elements",
                )  # fmt: skip

    def _nominal_compliance(self, compliance: Mapping[str, float]) -> dict[str, float]:
        """The nominal compliances, checked: revolute chain joints, finite values."""
        revolute = [j.name for j in self.chain if j.moving and j.kind == "revolute"]
        out = {}
        for joint, value in compliance.items():
            if joint not in revolute:
                raise InvalidArgument(
                    "compliance", f"{joint!r} is not a revolute joint of the chain to "
                    f"{self.frame!r}; valid: {', '.join(revolute)}"
                )  # fmt: skip
            if not np.isfinite(value):
                raise InvalidArgument("compliance", f"{joint}: {value!r} is not finite [rad/Nm]")
            out[joint] = float(value)
        return out

    @property
    def compliances(self) -> list[tuple[int, int]]:
        """``(column, Pinocchio joint index)`` of each selected compliance parameter (the
        columns of :attr:`deflecting`)."""
        return [(column, joint_id) for _, joint_id, column, _ in self.deflecting
                if column is not None]  # fmt: skip

    def compliance_values(self, theta: object) -> dict[str, float]:
        """Every deflecting joint's compliance at ``theta`` [rad/Nm] (nominal plus change):
        what ``frames.json`` writes."""
        theta = self.check(theta)
        return {name: c0 + (0.0 if column is None else float(theta[column]))
                for name, _, column, c0 in self.deflecting}  # fmt: skip

    @property
    def joint_motions(self) -> dict[int, JointMotion | None]:
        """:func:`adaptkin.model.chain_passes.joint_motion` of the nominal model's joints on the
        frame's chain, by Pinocchio index (kinds and axes, the same at any ``theta``: offsets
        and rotations change placements only), read once."""
        if self._motions is None:
            model = self.robot.model
            chain = model.supports[int(model.frames[self.frame_id].parentJoint)]
            self._motions = {int(j): joint_motion(model, int(j)) for j in list(chain)[1:]}
        return self._motions

    def gravity_torques(self, q: np.ndarray) -> np.ndarray:
        """``tau (K, n_d)`` [Nm] of the joints of :attr:`deflecting` at the configurations ``q``
        (K, nq), on :attr:`torques` (:func:`adaptkin.model.compliance.gravity_torques`); the
        last ``q``'s are kept (a fit evaluates the same configurations at every step)."""
        q = np.ascontiguousarray(q, dtype=float)
        key = q.tobytes() + bytes(str(q.shape), "ascii")
        if self._torques is None or self._torques[0] != key:
            joints = [j for _, j, _, _ in self.deflecting]
            if self._torque_data is None:
                self._torque_data = self.torques.model.createData()
            self._torques = (key, gravity_torques(self.torques.model, q, joints,
                                                  self._torque_data))  # fmt: skip
        return self._torques[1]

    def deflected(self, q: np.ndarray, theta: object) -> tuple[np.ndarray, np.ndarray]:
        """``(q', tau)``: the configurations ``q`` (K, nq) deflected by the compliances at
        ``theta`` (:meth:`compliance_values`; :func:`adaptkin.model.compliance.deflect`) and
        the gravity torques ``tau`` (K, n_d) [Nm] of :attr:`deflecting`'s joints
        (:meth:`gravity_torques`); ``q`` itself (not a copy) when none deflects."""
        if not self.deflecting:
            return q, np.empty((len(q), 0))
        tau = self.gravity_torques(q)
        values = np.array(list(self.compliance_values(theta).values()))
        joints = [j for _, j, _, _ in self.deflecting]
        return deflect(self.robot.model, q, joints, tau * values), tau

    # --------------------------------------------------------------------- the parts of theta
    def _values(self, theta: np.ndarray, owner: str) -> dict[int, float]:
        return {self.parameters[k].axis: float(theta[k]) for k in self._columns.get(owner, [])}

    def origin(self, joint: str, theta: np.ndarray) -> pin.SE3:
        """The URDF origin of chain joint ``joint`` at ``theta`` (offset folded in)."""
        nominal = self._origins[joint]
        values = self._values(theta, joint)
        d = np.array([values.get(a, 0.0) for a in range(3)])
        w = np.array([values.get(3 + a, 0.0) for a in range(3)])
        rotation = nominal.rotation @ pin.exp3(w)
        origin = pin.SE3(rotation, nominal.translation + d)
        offset = self._offset(joint, theta)
        if offset != 0.0:
            axis = self._axes[joint]
            if self._kind(joint) == "prismatic":
                origin = origin * pin.SE3(np.eye(3), offset * axis)
            else:
                origin = origin * pin.SE3(pin.exp3(offset * axis), np.zeros(3))
        return origin

    def _offset(self, joint: str, theta: np.ndarray) -> float:
        for k in self._columns.get(joint, []):
            if self.parameters[k].kind == "offset":
                return float(theta[k])
        return 0.0

    def _kind(self, joint: str) -> str:
        return next(j.kind for j in self.chain if j.name == joint)

    def base_pose(self, theta: np.ndarray) -> pin.SE3:
        """``T_b`` at ``theta``: the URDF root in the measurement frame."""
        values = self._values(theta, "base")
        d = np.array([values.get(a, 0.0) for a in range(3)])
        w = np.array([values.get(3 + a, 0.0) for a in range(3)])
        return pin.SE3(self.base.rotation @ pin.exp3(w), self.base.translation + d)

    def marker_position(self, theta: np.ndarray) -> np.ndarray:
        """``m`` at ``theta`` (3,) [m], in the task frame."""
        values = self._values(theta, "marker")
        return self.marker + np.array([values.get(a, 0.0) for a in range(3)])

    def origins(self, theta: object) -> dict[str, pin.SE3]:
        """The changed URDF origins at ``theta``: joint -> origin (what a calibrated URDF
        writes)."""
        theta = self.check(theta)
        joints = {
            p.owner for p in self.parameters if p.kind in ("translation", "rotation", "offset")
        }
        return {j.name: self.origin(j.name, theta) for j in self.chain if j.name in joints}

    def urdf_text(self, theta: object) -> str:
        """The nominal URDF with the origins of ``theta`` written into it."""
        root = etree.fromstring(etree.tostring(self._tree))
        joints = {j.get("name"): j for j in root.findall("joint")}
        for name, origin in self.origins(theta).items():
            element = joints[name].find("origin")
            if element is None:
                element = etree.SubElement(joints[name], "origin")
            element.set("xyz", " ".join(repr(float(v)) for v in origin.translation))
            rpy = pin.rpy.matrixToRpy(origin.rotation)
            element.set("rpy", " ".join(repr(float(v)) for v in rpy))
        return etree.tostring(root, encoding="unicode")

    def robot_at(self, theta: object) -> Robot:
        """The robot whose URDF origins carry ``theta`` (base and marker are not in it).

        Kinematically the model Pinocchio builds from :meth:`urdf_text` (every joint placement
        and frame placement, to round-off; ``tests/model/test_geometric_model.py``), made by
        writing the changed origins into a copy of the nominal model instead of parsing the
        URDF again; the inertias stay the nominal model's (Pinocchio merges the inertias of
        fixed links into their parent joint with the fixed origins, which the kinematics never
        reads; the gravity compliances' torques come from the nominal model)."""
        origins = self.origins(theta)
        model = pin.Model(self.robot.model)
        if origins:
            local = list(self._locals)
            for name, origin in origins.items():
                local[self._frame_of[name]] = origin
            _place_frames(model, local)
        return Robot(model, None, self.robot.package_dirs, self.robot.name)

    def linearize(self, theta: object) -> Linearization:
        """The model and its ``theta``-Jacobian maps at ``theta`` (:class:`Linearization`)."""
        return Linearization(self, self.check(theta).copy())

    def measure(self, q: np.ndarray, theta: object) -> tuple[np.ndarray, np.ndarray]:
        """``(x (3,), R (3, 3))`` at the full configuration ``q`` (one-off; use a
        :class:`Linearization` for many configurations)."""
        m = self.linearize(theta).evaluate(q)
        return m.x, m.R


def _frame_locals(model: pin.Model) -> list[pin.SE3]:
    """Each frame's placement relative to its parent frame in the nominal ``model``; for a
    URDF joint's frame (``JOINT`` or ``FIXED_JOINT``) that is the joint's URDF origin (for a
    moving joint: its joint placement relative to the parent frame).

    Pinocchio's URDF parser adds frames parents first: the child link's ``BODY`` frame after
    the joint's frame, a joint's frame after its parent link's ``BODY`` frame."""
    local = [pin.SE3.Identity() for _ in range(model.nframes)]
    for i in range(1, model.nframes):
        f = model.frames[i]
        parent = model.frames[int(f.parentFrame)].placement
        placed = (
            model.jointPlacements[int(f.parentJoint)]
            if f.type == pin.FrameType.JOINT
            else f.placement
        )
        local[i] = parent.inverse() * placed
    return local


def _place_frames(model: pin.Model, local: list[pin.SE3]) -> None:
    """Write the placements that ``local`` (:func:`_frame_locals`, some origins changed)
    implies into ``model``: frame ``i`` at ``placement(parent frame) * local[i]`` in its parent
    joint, a moving joint's placement at that product and its frame at the identity."""
    for i in range(1, model.nframes):
        f = model.frames[i]
        placed = model.frames[int(f.parentFrame)].placement * local[i]
        if f.type == pin.FrameType.JOINT:
            model.jointPlacements[int(f.parentJoint)] = placed
        else:
            f.placement = placed
