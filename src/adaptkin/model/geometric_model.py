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
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from lxml import etree

from adaptkin._kernels.geometry import LinearizationMaps, measurement_batch, measurement_eval
from adaptkin.exceptions import InvalidArgument, URDFError
from adaptkin.model.chain_passes import CHUNK, ChainPasses, JointMotion, joint_motion
from adaptkin.model.geometry_parameters import (
    ChainJoint,
    GeometryParameter,
    chain_joints,
    select_parameters,
)
from adaptkin.model.mimic import frame_kinematic_regressor, has_mimic
from adaptkin.model.robot import Robot

__all__ = ["GeometricModel", "Linearization", "LinearizationMaps", "Measurement"]


def _adjoint(M: pin.SE3) -> np.ndarray:
    """``Ad(M)`` (6, 6) acting on twists ``(v, w)``."""
    return np.asarray(M.action)


@dataclass
class Measurement:
    """The model's prediction at one configuration.

    Attributes:
        x: Measured point (3,) in the measurement frame [m].
        R: Orientation ``R_b R_f`` (3, 3).
        Y: ``d(x, phi_R)/d theta`` (6, p): rows x, y, z, then rx, ry, rz.
        J: ``d(x, phi_R)/dq`` (6, nv) of the measured point (measurement-frame axes).
    """

    x: np.ndarray
    R: np.ndarray
    Y: np.ndarray
    J: np.ndarray


class GeometricModel:
    """A URDF arm measured by a tracker, with the selected geometric parameters.

    Args:
        robot: The nominal robot (loaded from a URDF file, whose origins are edited).
        frame: Task frame (URDF link or fixed joint), the frame that carries the marker.
        patterns: Parameter names or globs (:mod:`adaptkin.model.geometry_parameters`).
        base: Nominal pose of the URDF root in the measurement frame (default identity).
        marker: Nominal marker position in the task frame (3,) [m] (default its origin).

    Raises:
        URDFError: The robot has no URDF file to edit.
        ParameterNotFound, InvalidArgument: A pattern matches nothing or does not apply.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        patterns: str | Iterable[str],
        base: pin.SE3 | None = None,
        marker: Sequence[float] | np.ndarray | None = None,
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
        self._origins: dict[str, pin.SE3] = {}
        self._axes: dict[str, np.ndarray] = {}
        for joint in self.chain:
            f = model.frames[joint.frame_id]
            link = model.frames[int(f.parentFrame)].placement
            placed = model.jointPlacements[joint.joint_id] if joint.moving else f.placement
            self._origins[joint.name] = link.inverse() * placed
            if joint.moving:
                S = np.asarray(data.joints[joint.joint_id].S).reshape(6)
                self._axes[joint.name] = S[:3] if joint.kind == "prismatic" else S[3:]
        self._tree = etree.parse(str(robot.urdf_path))
        self._motions: dict[int, JointMotion | None] | None = None
        self._columns = {
            owner: [k for k, p in enumerate(self.parameters) if p.owner == owner]
            for owner in {p.owner for p in self.parameters}
        }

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

    @property
    def size(self) -> int:
        """Number of parameters p."""
        return len(self.parameters)

    def units(self) -> list[str]:
        """Unit of each parameter, ``"m"`` or ``"rad"``."""
        return [p.unit for p in self.parameters]

    def check(self, theta: object, argument: str = "theta") -> np.ndarray:
        """``theta`` as a finite (p,) array, or :class:`InvalidArgument`."""
        array = np.asarray(theta, dtype=float)
        if array.shape != (self.size,) or not np.all(np.isfinite(array)):
            raise InvalidArgument(
                argument, f"expected {self.size} finite values ({', '.join(self.names)})"
            )
        return array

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
        """The robot whose URDF origins carry ``theta`` (base and marker are not in it)."""
        model = pin.buildModelFromXML(self.urdf_text(theta), mimic=True)
        return Robot(model, None, self.robot.package_dirs, self.robot.name)

    def linearize(self, theta: object) -> Linearization:
        """The model and its ``theta``-Jacobian maps at ``theta`` (:class:`Linearization`)."""
        return Linearization(self, self.check(theta).copy())

    def measure(self, q: np.ndarray, theta: object) -> tuple[np.ndarray, np.ndarray]:
        """``(x (3,), R (3, 3))`` at the full configuration ``q`` (one-off; use a
        :class:`Linearization` for many configurations)."""
        m = self.linearize(theta).evaluate(q)
        return m.x, m.R


class Linearization:
    """The model at ``theta_L``: predictions and Jacobians at any ``q`` (module docstring).

    Args:
        geometry: The model.
        theta: The linearisation point (p,).
    """

    def __init__(self, geometry: GeometricModel, theta: np.ndarray) -> None:
        self.geometry, self.theta = geometry, theta
        self.robot = geometry.robot_at(theta)
        model = self.robot.model
        self.model, self.data = model, model.createData()
        self.frame_id = model.getFrameId(geometry.frame)
        # checked once: has_mimic walks the joints (about 13 us), too slow for every step
        self._mimic = has_mimic(model)
        self._chain: ChainPasses | None = None  # built at the first evaluate_many
        if self.frame_id >= model.nframes:  # pragma: no cover - same URDF, same names
            raise URDFError(f"frame {geometry.frame!r} lost when rebuilding the model")
        self.base = geometry.base_pose(theta)
        self.marker = geometry.marker_position(theta)
        p = geometry.size
        nj = model.njoints - 1
        self._A = np.zeros((6 * nj, p))  # xi = K_local @ A + C for the chain's parameters
        self._C = np.zeros((6, p))
        self._base_t: list[int] = []
        self._base_w: list[int] = []
        self._marker: list[int] = []
        chain = geometry.chain
        frame = model.frames[self.frame_id]
        for index, joint in enumerate(chain):
            columns = geometry._columns.get(joint.name, [])
            if not columns:
                continue
            E = self._perturbation_map(joint, theta, columns)
            host = next((c for c in chain[index:] if c.moving), None)
            if host is not None:
                placed = self._placement(joint)
                host_placement = model.jointPlacements[host.joint_id]
                rest = placed.inverse() * host_placement
                block = slice(6 * (host.joint_id - 1), 6 * host.joint_id)
                self._A[block, columns] += _adjoint(rest.inverse()) @ E
            else:
                rest = self._placement(joint).inverse() * frame.placement
                self._C[:, columns] += _adjoint(rest.inverse()) @ E
        for k, parameter in enumerate(geometry.parameters):
            if parameter.kind == "base":
                (self._base_t if parameter.axis < 3 else self._base_w).append(k)
            elif parameter.kind == "marker":
                self._marker.append(k)
        w_b = np.array([0.0, 0.0, 0.0])
        for k in self._base_w:
            w_b[geometry.parameters[k].axis - 3] = theta[k]
        self._Jr_base = pin.Jexp3(w_b)
        axes = geometry.parameters

        def table(columns: list[int]) -> np.ndarray:
            rows = [[k, axes[k].axis % 3] for k in columns]
            return np.array(rows, dtype=np.int64).reshape(-1, 2)

        self._marker_columns = table(self._marker)
        self._base_t_columns = table(self._base_t)
        self._base_w_columns = table(self._base_w)
        self._xi = np.zeros((6, p))
        # A in the kernel's sparse form: each column has one non-zero 6-row block, its host's
        nonzero = np.any(self._A.reshape(nj, 6, p) != 0.0, axis=1)  # (joint block, column)
        first = np.argmax(nonzero, axis=0)
        self._A_host = np.where(nonzero.any(axis=0), first, -1).astype(np.int64)
        self._A_block = np.zeros((p, 6))
        for c in np.flatnonzero(self._A_host >= 0):
            self._A_block[c] = self._A[6 * first[c] : 6 * first[c] + 6, c]

    def _placement(self, joint: ChainJoint) -> pin.SE3:
        """Placement of ``joint``'s frame relative to its parent joint, in the rebuilt model."""
        model = self.model
        if joint.moving:
            return model.jointPlacements[model.getJointId(joint.name)]
        fid = model.getFrameId(joint.name, pin.FrameType.FIXED_JOINT)
        return model.frames[fid].placement

    def _perturbation_map(
        self, joint: ChainJoint, theta: np.ndarray, columns: list[int]
    ) -> np.ndarray:
        """``E`` (6, len(columns)): the right perturbation of the origin per parameter."""
        geometry = self.geometry
        origin = geometry.origin(joint.name, theta)
        offset = geometry._offset(joint.name, theta)
        values = geometry._values(theta, joint.name)
        w = np.array([values.get(3 + a, 0.0) for a in range(3)])
        # the folded offset X comes after the rotation: O' = O_rot(w) X, so a rotation change
        # is O' Exp6(Ad(X^-1) (0, J_r(w) dw))
        X = pin.SE3.Identity()
        if offset != 0.0:
            axis = geometry._axes[joint.name]
            X = (
                pin.SE3(np.eye(3), offset * axis)
                if joint.kind == "prismatic"
                else pin.SE3(pin.exp3(offset * axis), np.zeros(3))
            )
        rotation_map = _adjoint(X.inverse())[:, 3:] @ pin.Jexp3(w)  # (6, 3)
        E = np.zeros((6, len(columns)))
        for c, k in enumerate(columns):
            parameter = geometry.parameters[k]
            if parameter.kind == "translation":
                E[:3, c] = origin.rotation.T[:, parameter.axis]
            elif parameter.kind == "rotation":
                E[:, c] = rotation_map[:, parameter.axis - 3]
            elif joint.kind == "prismatic":  # offset along the axis
                E[:3, c] = geometry._axes[joint.name]
            else:  # offset about the axis
                E[3:, c] = geometry._axes[joint.name]
        return E

    @property
    def maps(self) -> LinearizationMaps:
        """The kernel's constants at this linearisation (arrays owned by this object)."""
        return LinearizationMaps(
            self._A_host, self._A_block, self._C, self.base.rotation.copy(),
            self.base.translation.copy(), self.marker, self._marker_columns, self._base_t_columns,
            self._base_w_columns, self._Jr_base,
        )  # fmt: skip

    def pinocchio_pass(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(J6, K, H)`` at the full configuration ``q``: the frame's Jacobian
        (``LOCAL_WORLD_ALIGNED``), its kinematic regressor (``LOCAL``) and its pose (4, 4)."""
        model, data, fid = self.model, self.data, self.frame_id
        J6 = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pose = pin.updateFramePlacement(model, data, fid)
        K = (
            frame_kinematic_regressor(model, data, fid, pin.LOCAL)
            if self._mimic
            else pin.computeFrameKinematicRegressor(model, data, fid, pin.LOCAL)
        )
        return J6, K, pose.homogeneous

    def frame_passes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H (K, 4, 4), K (K, 6, 6 (njoints - 1)))`` at configurations ``q`` (K, nq): what
        :meth:`pinocchio_pass` gives but the frame Jacobian, from one compiled call
        (:class:`adaptkin.model.chain_passes.ChainPasses`, built at the first call; Pinocchio's
        pass per configuration for chains it does not cover)."""
        if self._chain is None:
            motions = self.geometry.joint_motions
            self._chain = ChainPasses(self.model, self.frame_id, self.pinocchio_pass, motions)
        return self._chain.passes(q)

    def evaluate_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (K, 3), R (K, 3, 3), Y (K, 6, p))`` at configurations ``q`` (K, nq): the
        frame's poses and kinematic regressors from compiled forward kinematics along the
        chain (:class:`adaptkin.model.chain_passes.ChainPasses`; Pinocchio's pass per
        configuration for chains it does not cover), then one compiled call for all of them,
        in chunks of :data:`adaptkin.model.chain_passes.CHUNK` configurations."""
        q = np.ascontiguousarray(q, dtype=float)
        K, p = len(q), self.geometry.size
        x, R, Y = np.empty((K, 3)), np.empty((K, 3, 3)), np.empty((K, 6, p))
        m = self.maps
        for start in range(0, K, CHUNK):
            rows = slice(start, min(K, start + CHUNK))
            Hs, Ks = self.frame_passes(q[rows])
            J6s = np.empty((len(Hs), 6, 0))  # the q-Jacobians are not kept
            measurement_batch(
                J6s, Ks, Hs, m.A_host, m.A_block, m.C, m.base_R, m.base_t, m.marker,
                m.marker_columns, m.base_t_columns, m.base_w_columns, m.Jr_base, x[rows],
                R[rows], Y[rows],
            )  # fmt: skip
        return x, R, Y

    def evaluate(self, q: np.ndarray) -> Measurement:
        """Prediction, ``theta``-Jacobian and ``q``-Jacobian at the full configuration ``q``
        (one Pinocchio pass and :func:`adaptkin._kernels.geometry.measurement_eval`). The
        returned arrays are new."""
        J6, K, H = self.pinocchio_pass(q)
        x, R = np.empty(3), np.empty((3, 3))
        Y, J = np.empty((6, self.geometry.size)), np.empty((6, self.model.nv))
        measurement_eval(
            J6, K, H, self._A_host, self._A_block, self._C, self.base.rotation,
            self.base.translation, self.marker, self._marker_columns, self._base_t_columns,
            self._base_w_columns, self._Jr_base, x, R, Y, J, self._xi,
        )  # fmt: skip
        return Measurement(x, R, Y, J)
