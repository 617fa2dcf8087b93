r"""The regressor extractor: ``x = Y(q) phi + c(q)`` and ``J(q) tau = W(q, tau) phi + c_dot``.

For translation parameters (:mod:`adaptkin.model.parameters`) the world position of the task frame
is
exactly affine in ``phi``. Parameter ``p`` moves placements expressed in the frame of joint
``P_p`` along the constant unit vector ``u_p``; the frame's world position therefore changes by
``R_P(q) u_p`` per metre when that placement lies on the frame's chain, and not at all otherwise:

.. math::

    Y(q)_{:, p} = R_{P_p}(q)\, u_p \quad\text{(or 0)}, \qquad
    c(q) = x(q; \phi_0) - Y(q)\,\phi_0 .

Differentiating along ``qdot = tau`` (eq. (3) of the paper) with ``omega_P`` the world angular
velocity of joint ``P``:

.. math::

    W(q, \tau)_{:, p} = \dot Y_{:, p} = \omega_{P_p} \times (R_{P_p} u_p),
    \qquad \omega_P = \sum_{j \in \mathrm{supp}(P)} a_j \tau_j ,

with ``a_j`` the world axis of revolute joint ``j`` (zero for prismatic); a joint that mimics an
active joint ``j`` (:mod:`adaptkin.model.mimic`) adds ``multiplier * a_mimic`` to ``j``'s axis
(Pinocchio's Jacobian column of ``j``). ``W`` is linear in
``tau``: ``W(q, tau) = sum_j tau_j B_j(q)``, and the Jacobian for any parameter vector is
``J(q; phi) = J(q; phi_0) + sum_p (phi - phi_0)_p B_{:, p, :}``. Rotations do not depend on
translation parameters, so ``Y``, ``W`` and ``B`` are known exactly from the nominal model; the
orientation rows of ``Y``, ``W`` and ``B`` are zero and those of ``J`` are exact.

Frames: world (Pinocchio's root frame) for positions, velocities and Jacobians
(``LOCAL_WORLD_ALIGNED`` rows). Units: ``Y`` dimensionless [m/m], ``W`` [1/s], ``J`` [m/rad].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from adaptkin._kernels.chain_passes import chain_placement_rotations
from adaptkin._kernels.regressor import regressor_eval
from adaptkin.exceptions import InvalidTask, NotIdentifiable
from adaptkin.model.chain_passes import chain_arrays, joint_motion
from adaptkin.model.mimic import has_mimic
from adaptkin.model.parameters import ParameterSet, moves_frame
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

LWA = pin.LOCAL_WORLD_ALIGNED
#: The constants of :func:`adaptkin._kernels.chain_passes.chain_placement_rotations`.
_A = np.ndarray
_BlockMaps = tuple[_A, _A, _A, _A, _A, _A, _A, _A]


class RegressorMaps(NamedTuple):
    """The constants that turn one Pinocchio pass into ``Y`` and ``B``
    (:func:`adaptkin._kernels.regressor.regressor_eval`; see
    :meth:`KinematicRegressor._build_maps`).

    Attributes:
        kcol: Per parameter, the first column of the kinematic-regressor block that carries its
            parent joint's world rotation, or -1 for the task frame's own rotation; int (p,).
        u: Per parameter, the direction in the frame of that block (p, 3).
        moves: ``moves[k, j]`` 1 when active joint ``j`` rotates parameter ``k`` (p, n).
        rows: Task rows: 0-2 position x, y, z; 3-5 orientation; int (m,).
        vcols: Velocity index of each active joint; int (n,).
        phi0: Nominal parameter values (p,).
    """

    kcol: np.ndarray
    u: np.ndarray
    moves: np.ndarray
    rows: np.ndarray
    vcols: np.ndarray
    phi0: np.ndarray


@dataclass
class Kinematics:
    """Everything the controller needs at one configuration.

    Attributes:
        x_nominal: Task-frame position/orientation rows predicted by the nominal model, (m,).
            Orientation rows hold zeros (orientation is handled as an error, not a coordinate).
        Y: Position regressor (m, p); orientation rows are zero.
        c: Terms of ``x`` not in ``phi``, (m,): ``x = Y phi + c`` on the position rows.
        J_nominal: Task Jacobian of the nominal model (m, n) over the active joints.
        B: Velocity-regressor basis (m, p, n): ``W(q, tau) = B @ tau``.
        pose: World pose of the task frame in the nominal model.
    """

    x_nominal: np.ndarray
    Y: np.ndarray
    c: np.ndarray
    J_nominal: np.ndarray
    B: np.ndarray
    pose: pin.SE3

    def W(self, tau: np.ndarray) -> np.ndarray:
        """Velocity regressor ``W(q, tau)`` (m, p) [1/s] for joint velocities ``tau`` [rad/s]."""
        return self.B @ tau

    def jacobian(self, delta_phi: np.ndarray) -> np.ndarray:
        """Task Jacobian (m, n) of the model with ``phi = phi_0 + delta_phi``."""
        return self.J_nominal + delta_phi @ self.B  # sum_p delta_p B[:, p, :]


class KinematicRegressor:
    """Numeric regressor extractor for a parameter selection and a task.

    Args:
        robot: The nominal robot (never modified).
        parameters: The selected parameters ``phi``.
        task: Task frame, axes and active joints.

    Raises:
        NotIdentifiable: A selected parameter does not move the task frame at all.
        InvalidTask: A selected parameter lies between an active joint and a joint that mimics
            it on the frame's chain (its ``W`` would need that joint's own axis; not supported).
    """

    def __init__(self, robot: Robot, parameters: ParameterSet, task: Task) -> None:
        self.robot = robot
        self.parameters = parameters
        self.task = task
        model = robot.model
        self._model = model
        self._data = model.createData()
        relevant = [moves_frame(model, p, task.frame_id) for p in parameters.parameters]
        self.relevant = np.array(relevant, dtype=bool)
        if not self.relevant.all():
            off = [n for n, r in zip(parameters.names, relevant, strict=True) if not r]
            raise NotIdentifiable(
                f"selected parameters do not move frame {task.frame!r}",
                off,
                hint="select joints on the chain from the root to the task frame",
            )
        # Parent joint of each parameter, and which active joints rotate it.
        self._parent = np.array([p.parent_joint for p in parameters.parameters], dtype=int)
        self._u = np.array([p.direction for p in parameters.parameters]).reshape(-1, 3)
        active_ids = [robot.joint_id(n) for n in task.joints]
        # moves[p, j]: active joint j (or a joint that mimics it) supports parameter p's parent
        self._moves = self._moving_joints(robot, active_ids, task)
        self._v = np.array(task.v_indices, dtype=np.int64)  # (int64: the kernel's index type)
        self._rows = np.array(task.rows, dtype=np.int64)
        self._phi0 = parameters.nominal.copy()
        frame_joint = int(model.frames[task.frame_id].parentJoint)
        self._build_maps(frame_joint, [int(j) for j in model.supports[frame_joint]])

    def _moving_joints(self, robot: Robot, active_ids: list[int], task: Task) -> np.ndarray:
        """``moves`` (p, n): 1 when active joint ``j``, or a joint that mimics it, supports the
        parameter's parent joint (it then rotates the parameter's direction)."""
        model = self._model
        source = {m.joint_id: m.master_id for m in robot.mimic.values()}
        frame_chain = [int(i) for i in model.supports[int(model.frames[task.frame_id].parentJoint)]]
        moves = np.zeros((len(self.parameters), len(active_ids)))
        for k, P in enumerate(self._parent):
            chain = [int(i) for i in model.supports[int(P)]]
            for j, jid in enumerate(active_ids):
                driven = [i for i in chain if source.get(i, i) == jid]
                moves[k, j] = float(bool(driven))
                below = [i for i in frame_chain if i not in chain and source.get(i, i) == jid]
                if driven and below:
                    raise InvalidTask(
                        f"parameter {self.parameters.names[k]!r} lies between joint "
                        f"{model.names[driven[0]]!r} and {model.names[below[0]]!r}, which both "
                        f"follow {task.joints[j]!r} (URDF <mimic>) on the chain to "
                        f"{task.frame!r}; deselect it"
                    )
        return moves

    def _build_maps(self, frame_joint: int, chain: list[int]) -> None:
        r"""Constants that turn one Pinocchio pass into ``Y`` and ``B``.

        The world rotation of parameter ``p``'s parent joint ``P`` is read from what Pinocchio
        already computed: if a joint ``c`` of the chain hangs from ``P``, the translation block of
        ``c`` in the frame kinematic regressor ``K`` (``LOCAL_WORLD_ALIGNED``) is
        ``R_P M_c.rotation`` (``M_c = jointPlacements[c]``), so ``R_P u_p = K_c (M_c.rotation^T
        u_p)``; if ``P`` is the task frame's own joint, ``R_P u_p = R_f (F.rotation^T u_p)`` with
        ``R_f`` the frame's world rotation and ``F`` its placement. ``kcol[p]`` is the first
        column of ``K_c`` (``-1`` for ``R_f``) and ``u[p]`` the rotated vector; the products run
        compiled (:func:`adaptkin._kernels.regressor.regressor_eval`).
        """
        model = self._model
        p = len(self.parameters)
        child = {int(model.parents[c]): c for c in chain[1:]}
        kcol = np.full(p, -1, dtype=np.int64)
        u = np.zeros((p, 3))
        frame_rotation = model.frames[self.task.frame_id].placement.rotation
        for k, (P, direction) in enumerate(zip(self._parent, self._u, strict=True)):
            if int(P) == frame_joint:
                u[k] = frame_rotation.T @ direction
            else:
                c = child[int(P)]
                kcol[k] = 6 * (c - 1)
                u[k] = model.jointPlacements[c].rotation.T @ direction
        self._kcol, self._u_local = kcol, u
        self._use_k = bool(np.any(kcol >= 0))
        self._no_K = np.zeros((6, 6))
        # with mimic joints Pinocchio refuses the kinematic regressor: the kernel reads only the
        # translation blocks R_P M_c.rotation of the children c above, so only those are built
        self._mimic_blocks = [
            (int(model.parents[c]), model.jointPlacements[c].rotation.copy(), 6 * (c - 1))
            for c in sorted({int(col) // 6 + 1 for col in kcol if col >= 0})
        ]
        self._mimic_K = np.zeros((6, 6 * (model.njoints - 1))) if has_mimic(model) else None
        self._mimic_maps = None if self._mimic_K is None else self._compiled_blocks(frame_joint)

    def pinocchio_pass(self, q: np.ndarray) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
        """The Pinocchio calls of one evaluation at the full configuration ``q`` (nq,):
        ``computeFrameJacobian`` (forward kinematics and the frame's Jacobian in one pass),
        ``updateFramePlacement`` and, when a parameter sits before the frame's own joint,
        ``computeFrameKinematicRegressor`` (on models with mimic joints, which Pinocchio refuses,
        only the blocks the kernel reads, ``R_P M_c.rotation``, from ``data.oMi``; the formula
        of :func:`adaptkin.model.mimic.frame_kinematic_regressor`).

        Returns:
            ``(pose, J6, K)``: the frame's world pose, its Jacobian (6, nv)
            (``LOCAL_WORLD_ALIGNED``) and the kinematic regressor (or a placeholder).
        """
        model, data, frame = self._model, self._data, self.task.frame_id
        J6 = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        pose = pin.updateFramePlacement(model, data, frame)
        if not self._use_k:
            return pose, J6, self._no_K
        K = self._mimic_K
        if K is None:
            return pose, J6, pin.computeFrameKinematicRegressor(model, data, frame, LWA)
        if self._mimic_maps is not None:
            chain_placement_rotations(q, *self._mimic_maps, K)
            return pose, J6, K
        self._mimic_blocks_python(K)
        return pose, J6, K

    def _mimic_blocks_python(self, K: np.ndarray) -> None:
        """The blocks ``R_P M_c.rotation`` from ``data.oMi`` (after forward kinematics)."""
        for parent, rotation, col in self._mimic_blocks:
            K[:3, col : col + 3] = np.dot(self._data.oMi[parent].rotation, rotation)

    def _compiled_blocks(self, frame_joint: int) -> _BlockMaps | None:
        """The constants of :func:`adaptkin._kernels.chain_passes.chain_placement_rotations`
        for the blocks of :attr:`_mimic_blocks` (one compiled call instead of a Pinocchio
        access per block, 9 us a step on the Panda), when every joint of the frame's chain is
        revolute, continuous or prismatic and the kernel gives the Python blocks at three
        seeded configurations to 1e-12; None otherwise (the Python blocks are used)."""
        model = self._model
        chain = [int(j) for j in model.supports[frame_joint]][1:]
        motions = [joint_motion(model, j) for j in chain]
        if not self._mimic_blocks or any(m is None for m in motions):
            return None
        joints = [m for m in motions if m is not None]
        position = {j: k for k, j in enumerate(chain)}
        column = np.full(len(chain), -1, dtype=np.int64)
        for _parent, _rotation, col in self._mimic_blocks:
            column[position[col // 6 + 1]] = col
        maps = (*chain_arrays(model, chain, joints), column)
        rng = np.random.default_rng(0)
        K_python, K_compiled = np.zeros((2, 6, 6 * (model.njoints - 1)))
        for _ in range(3):
            q = pin.neutral(model)
            for iq, nq, *_ in joints:
                value = rng.uniform(-np.pi, np.pi)
                q[iq : iq + nq] = value if nq == 1 else (np.cos(value), np.sin(value))
            pin.forwardKinematics(model, self._data, q)
            self._mimic_blocks_python(K_python)
            chain_placement_rotations(q, *maps, K_compiled)
            if not np.allclose(K_python, K_compiled, rtol=0.0, atol=1e-12):
                return None
        return maps

    @property
    def maps(self) -> RegressorMaps:
        """The constants of :func:`adaptkin._kernels.regressor.regressor_eval` (read-only
        views)."""
        arrays = (self._kcol, self._u_local, self._moves, self._rows, self._v, self._phi0)
        views = []
        for array in arrays:
            view = array.view()
            view.setflags(write=False)
            views.append(view)
        return RegressorMaps(*views)

    @property
    def dim(self) -> tuple[int, int, int]:
        """(m, p, n): task axes, parameters, active joints."""
        return self.task.dim, len(self.parameters), self.task.n_joints

    def evaluate(self, q: np.ndarray) -> Kinematics:
        """Regressors and nominal Jacobian at the full configuration ``q`` (nq,).

        One Pinocchio pass (:meth:`pinocchio_pass`) and the products of
        :func:`adaptkin._kernels.regressor.regressor_eval`. Every returned array is new.
        """
        pose, J6, K = self.pinocchio_pass(np.asarray(q, dtype=float))
        m, p, n = self.dim
        x, Y, c = np.empty(m), np.empty((m, p)), np.empty(m)
        J, B = np.empty((m, n)), np.empty((m, p, n))
        regressor_eval(
            J6, K, pose.homogeneous, self._kcol, self._u_local, self._moves, self._rows,
            self._v, self._phi0, x, Y, c, J, B,
        )  # fmt: skip
        return Kinematics(x, Y, c, J, B, pose.copy())

    def position_regressor(self, q: np.ndarray) -> np.ndarray:
        """``Y(q)`` (m, p)."""
        return self.evaluate(q).Y

    def velocity_regressor(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``W(q, tau)`` (m, p) with ``J(q) tau = W(q, tau) phi + dc/dt``."""
        return self.evaluate(q).W(np.asarray(tau, dtype=float))
