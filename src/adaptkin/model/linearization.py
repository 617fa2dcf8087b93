r"""The full geometric model linearised at ``theta_L``: its predictions and their Jacobians at any
configuration (:class:`Linearization`, made by :meth:`adaptkin.model.geometric_model.
GeometricModel.linearize`).

The equations, frames and units are those of :mod:`adaptkin.model.geometric_model`'s docstring:
a change of chain joint ``k``'s origin is the right perturbation ``O_k Exp6(E_k dtheta_k)``
(:meth:`Linearization._perturbation_map` gives ``E_k`` per parameter kind), carried to the task
frame's local twist through the first moving joint at or below ``k`` (the matrices ``A`` and
``C``: ``xi = K_local A + C``, ``K_local`` Pinocchio's frame kinematic regressor), then to the
measured point and orientation with the base and the marker
(:func:`adaptkin._kernels.geometry.measurement_eval`): rows x, y, z [m/m, m/rad], then
rx, ry, rz (a rotation vector in the measurement frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from adaptkin._kernels.geometry import (
    LinearizationMaps,
    deflect_one,
    measurement_batch,
    measurement_eval,
    through_deflection,
)
from adaptkin.exceptions import URDFError
from adaptkin.model.chain_passes import CHUNK, ChainPasses
from adaptkin.model.compliance import deflect, gravity_torques
from adaptkin.model.geometry_parameters import ChainJoint
from adaptkin.model.mimic import frame_kinematic_regressor, has_mimic

if TYPE_CHECKING:
    from adaptkin.model.geometric_model import GeometricModel

__all__ = ["Linearization", "LinearizationMaps", "Measurement"]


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
        self.frame_id = self.robot.frame_id(geometry.frame)  # a link named as a joint: the link
        # checked once: has_mimic walks the joints (about 13 us), too slow for every step
        self._mimic = has_mimic(model)
        self._chain: ChainPasses | None = None  # built at the first evaluate_many
        self._step: tuple[pin.Model, pin.Data, np.ndarray, np.ndarray] | None = None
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
        compliance_of = {name: k for name, _, k, _ in geometry.deflecting if k is not None}
        for index, joint in enumerate(chain):
            columns = geometry._columns.get(joint.name, [])
            if joint.name in compliance_of:
                columns = [*columns, compliance_of[joint.name]]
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
        # compliances: offset-like columns (E of an offset, below), scaled by tau after the
        # kernel; every deflecting joint's compliance at theta, nominal plus change
        deflecting = geometry.deflecting
        self._comp_columns = [k for _, _, k, _ in deflecting if k is not None]
        self._comp_of = np.array([d for d, (_, _, k, _) in enumerate(deflecting)
                                  if k is not None], dtype=np.int64)  # fmt: skip
        self._comp_values = np.array(list(geometry.compliance_values(theta).values()))
        self._row = np.empty(len(self._comp_values))  # through_deflection's scratch
        self._q_deflected = np.empty(self.model.nq)  # step_pass's deflected configuration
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
            else:  # offset (or a compliance's deflection) about the axis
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

    @property
    def scaled_columns(self) -> np.ndarray:
        """The compliances' columns (n_c,), int: the kernel's offset-like column of each, times
        its joint's gravity torque (:meth:`step_pass`, :meth:`deflected_passes`)."""
        return np.array(self._comp_columns, dtype=np.int64)

    def _online(self) -> tuple[pin.Model, pin.Data, np.ndarray, np.ndarray]:
        """The online passes' torque model, its own Data, the deflecting joints' velocity
        columns, and their slots in ``q`` and widths (2, n_d): rows ``idx_q`` and ``nq`` (2 for a
        continuous joint's ``(cos, sin)``). :meth:`step_pass` uses them for one configuration, one
        ``computeGeneralizedGravityDerivatives`` (the torques and their derivatives) and one
        compiled deflection, without the per-call index lists and cache key of
        :meth:`deflected` (going through it for the rebuild's points too raised the compliant
        bench case's p99 from 150-176 us to 193-206 us in two runs)."""
        if self._step is None:
            model = self.geometry.torques.model
            joints = [self.model.joints[j] for _, j, _, _ in self.geometry.deflecting]
            v = np.array([model.joints[j].idx_v for _, j, _, _ in self.geometry.deflecting])
            slots = np.array([[j.idx_q for j in joints], [j.nq for j in joints]], dtype=np.int64)
            self._step = (model, model.createData(), v, slots)
        return self._step

    def step_pass(
        self, q: np.ndarray, scales: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pinocchio_pass` at the full configuration ``q`` deflected by the
        compliances (:meth:`deflected`), its Jacobian with respect to the measured joints
        (:meth:`_through_deflection`: the control law's), the gravity torques [Nm] of
        :attr:`scaled_columns`' joints written into ``scales`` (n_c,): the online step's pass
        (:mod:`adaptkin._kernels.geometric_step`); :meth:`pinocchio_pass` itself for a rigid
        model."""
        if not self.geometry.deflecting:
            return self.pinocchio_pass(q)
        model, data, v, slots = self._online()
        dtau = pin.computeGeneralizedGravityDerivatives(model, data, q)  # and data.g, tau_g(q)
        q_d = self._q_deflected
        deflect_one(q, data.g, v, slots[0], slots[1], self._comp_values, self._comp_of, q_d,
                    scales)  # fmt: skip
        J6, K, H = self.pinocchio_pass(q_d)
        return self._through_deflection(J6, dtau, v), K, H

    def _through_deflection(self, J6: np.ndarray, dtau: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The frame Jacobian with respect to the *measured* joints: ``x(q) = f(q')``, ``q' = q
        + C tau_g(q)``, so ``dx/dq = J(q') (I + C dtau_g/dq)``; ``J6`` is ``J(q')`` (6, nv),
        ``dtau`` Pinocchio's ``dtau_g/dq`` (nv, nv) at ``q``, ``v`` the deflecting joints'
        velocity columns, ``C`` their compliances at ``theta_L``; ``J6`` (Pinocchio's, a new
        array per pass) is changed in place, by the compiled
        :func:`adaptkin._kernels.geometry.through_deflection` (the same in numpy operations
        took 12 us a step)."""
        through_deflection(J6, dtau, v, self._comp_values, self._row)
        return J6

    def deflected_passes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(H, K, scales (K, n_c))``: :meth:`frame_passes` at the configurations ``q``
        deflected by the compliances, and the gravity torques of :attr:`scaled_columns`'
        joints (a rebuild's points, :class:`adaptkin.control.rebuild.Rebuild`): what
        :meth:`deflected` gives, in the online passes' own Data and without its cache."""
        q = np.ascontiguousarray(q, dtype=float)
        if not self.geometry.deflecting:
            return (*self.frame_passes(q), np.empty((len(q), 0)))
        model, data, _, _ = self._online()
        joints = [j for _, j, _, _ in self.geometry.deflecting]
        tau = gravity_torques(model, q, joints, data)
        q_d = deflect(self.model, q, joints, tau * self._comp_values)
        Hs, Ks = self.frame_passes(np.ascontiguousarray(q_d))
        return Hs, Ks, np.ascontiguousarray(tau[:, self._comp_of])

    def frame_passes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H (K, 4, 4), K (K, 6, 6 (njoints - 1)))`` at configurations ``q`` (K, nq): what
        :meth:`pinocchio_pass` gives but the frame Jacobian, from one compiled call
        (:class:`adaptkin.model.chain_passes.ChainPasses`, built at the first call; Pinocchio's
        pass per configuration for chains it does not cover)."""
        if self._chain is None:
            motions = self.geometry.joint_motions
            self._chain = ChainPasses(self.model, self.frame_id, self.pinocchio_pass, motions)
        return self._chain.passes(q)

    def deflected(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q', tau)``: :meth:`~adaptkin.model.geometric_model.GeometricModel.deflected` at
        this linearisation's ``theta``."""
        return self.geometry.deflected(q, self.theta)

    def evaluate_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (K, 3), R (K, 3, 3), Y (K, 6, p))`` at configurations ``q`` (K, nq): the
        frame's poses and kinematic regressors from compiled forward kinematics along the
        chain (:class:`adaptkin.model.chain_passes.ChainPasses`; Pinocchio's pass per
        configuration for chains it does not cover), then one compiled call for all of them,
        in chunks of :data:`adaptkin.model.chain_passes.CHUNK` configurations (at the deflected
        configurations when the model has compliances, :meth:`deflected`)."""
        q, tau = self.deflected(np.ascontiguousarray(q, dtype=float))
        q = np.ascontiguousarray(q)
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
        if self._comp_columns:
            Y[:, :, self._comp_columns] *= tau[:, None, self._comp_of]
        return x, R, Y

    def evaluate(self, q: np.ndarray) -> Measurement:
        """Prediction, ``theta``-Jacobian and ``q``-Jacobian at the full configuration ``q``
        (one Pinocchio pass and :func:`adaptkin._kernels.geometry.measurement_eval`). The
        returned arrays are new. With compliances, the online step's pass (:meth:`step_pass`:
        at the deflected configuration, ``J`` with respect to the measured joints through the
        deflection, the torques computed once)."""
        torques = np.empty(len(self._comp_columns))
        J6, K, H = self.step_pass(np.ascontiguousarray(q, dtype=float), torques)
        x, R = np.empty(3), np.empty((3, 3))
        Y, J = np.empty((6, self.geometry.size)), np.empty((6, self.model.nv))
        measurement_eval(
            J6, K, H, self._A_host, self._A_block, self._C, self.base.rotation,
            self.base.translation, self.marker, self._marker_columns, self._base_t_columns,
            self._base_w_columns, self._Jr_base, x, R, Y, J, self._xi,
        )  # fmt: skip
        if self._comp_columns:
            Y[:, self._comp_columns] *= torques
        return Measurement(x, R, Y, J)
