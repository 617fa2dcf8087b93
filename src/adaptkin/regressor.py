r"""The regressor extractor: ``x = Y(q) phi + c(q)`` and ``J(q) tau = W(q, tau) phi + c_dot``.

For translation parameters (:mod:`adaptkin.parameters`) the world position of the task frame is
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

with ``a_j`` the world axis of revolute joint ``j`` (zero for prismatic). ``W`` is linear in
``tau``: ``W(q, tau) = sum_j tau_j B_j(q)``, and the Jacobian for any parameter vector is
``J(q; phi) = J(q; phi_0) + sum_p (phi - phi_0)_p B_{:, p, :}``. Rotations do not depend on
translation parameters, so ``Y``, ``W`` and ``B`` are known exactly from the nominal model; the
orientation rows of ``Y``, ``W`` and ``B`` are zero and those of ``J`` are exact.

Frames: world (Pinocchio's root frame) for positions, velocities and Jacobians
(``LOCAL_WORLD_ALIGNED`` rows). Units: ``Y`` dimensionless [m/m], ``W`` [1/s], ``J`` [m/rad].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import NotIdentifiable
from .parameters import ParameterSet, moves_frame
from .robot import Robot
from .task import Task


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A slice equal to the integer ``index`` when it is a contiguous increasing run."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def _index(rows: np.ndarray, columns: np.ndarray) -> tuple[slice | np.ndarray, ...]:
    """Basic (slice) indexing for a rows x columns block when both are contiguous runs,
    else an ``np.ix_`` fancy index (slower)."""
    row_index, column_index = _as_slice(rows), _as_slice(columns)
    if isinstance(row_index, slice) and isinstance(column_index, slice):
        return row_index, column_index
    return np.ix_(rows, columns)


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
        # moves[p, j]: active joint j is in the support of parameter p's parent joint
        self._moves = np.array(
            [[jid in set(model.supports[int(P)]) for jid in active_ids] for P in self._parent],
            dtype=float,
        ).reshape(len(parameters), len(active_ids))
        self._v = np.array(task.v_indices, dtype=int)
        self._rows = np.array(task.rows, dtype=int)
        self._pos = np.array([k for k, r in enumerate(task.rows) if r < 3], dtype=int)
        self._pos_axes = self._rows[self._pos]
        self._phi0 = parameters.nominal.copy()
        frame_joint = int(model.frames[task.frame_id].parentJoint)
        self._build_maps(frame_joint, [int(j) for j in model.supports[frame_joint]])

    def _build_maps(self, frame_joint: int, chain: list[int]) -> None:
        r"""Constant maps that turn one Pinocchio pass into ``Y`` and ``B`` with a few products.

        The world rotation of parameter ``p``'s parent joint ``P`` is read from what Pinocchio
        already computed: if a joint ``c`` of the chain hangs from ``P``, the translation block of
        ``c`` in the frame kinematic regressor ``K`` (``LOCAL_WORLD_ALIGNED``) is
        ``R_P M_c.rotation`` (``M_c = jointPlacements[c]``), so ``R_P u_p = K_c (M_c.rotation^T
        u_p)``; if ``P`` is the task frame's own joint, ``R_P u_p = R_f (F.rotation^T u_p)`` with
        ``R_f`` the frame's world rotation and ``F`` its placement. Hence
        ``Y_{xyz} = K_{:3} C_K + R_f C_F`` with constant ``C_K`` (6 (njoints - 1), p) and
        ``C_F`` (3, p). The velocity basis is
        ``B_{k, p, j} = moves_{p j} (a_j \times Y_{xyz, p})_k = sum_i T_{p k i} a_{i j}`` with
        ``T_{p k i} = sum_l \epsilon_{k i l} Y_{l p}``, a fixed contraction.
        """
        model = self._model
        p = len(self.parameters)
        child = {int(model.parents[c]): c for c in chain[1:]}
        c_k = np.zeros((6 * (model.njoints - 1), p))
        c_f = np.zeros((3, p))
        frame_rotation = model.frames[self.task.frame_id].placement.rotation
        for k, (P, u) in enumerate(zip(self._parent, self._u, strict=True)):
            if int(P) == frame_joint:
                c_f[:, k] = frame_rotation.T @ u
            else:
                c = child[int(P)]
                c_k[6 * (c - 1) : 6 * (c - 1) + 3, k] = model.jointPlacements[c].rotation.T @ u
        self._use_k = bool(np.any(c_k))
        self._use_f = bool(np.any(c_f))
        self._c_k, self._c_f = c_k, c_f
        # A[k, l, j] = sum_i epsilon[k, i, l] a_ij, so (a_j x y)_k = sum_l A[k, l, j] y_l; only
        # the task's position rows k are built.
        epsilon = np.zeros((3, 3, 3))  # Levi-Civita epsilon[k, i, l]
        for k, i, l_ in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            epsilon[k, i, l_], epsilon[k, l_, i] = 1.0, -1.0
        axes = self._pos_axes
        self._skew = np.ascontiguousarray(epsilon[axes].transpose(0, 2, 1).reshape(-1, 3))
        self._n_pos = axes.size
        self._angular = _index(np.array([3, 4, 5]), self._v)
        self._jacobian_index = _index(self._rows, self._v)
        self._pos_index = _as_slice(axes)
        self._pos_rows = _as_slice(self._pos)  # task rows of the position axes
        self._only_position = self._pos.size == self.task.dim

    @property
    def dim(self) -> tuple[int, int, int]:
        """(m, p, n): task axes, parameters, active joints."""
        return self.task.dim, len(self.parameters), self.task.n_joints

    def evaluate(self, q: np.ndarray) -> Kinematics:
        """Regressors and nominal Jacobian at the full configuration ``q`` (nq,).

        One Pinocchio pass (``computeJointJacobians``, ``updateFramePlacement``,
        ``getFrameJacobian`` and, when a parameter sits before the frame's own joint,
        ``computeFrameKinematicRegressor``) and a few fixed products (see :meth:`_build_maps`).
        Every returned array is new (views only of arrays made in this call).
        """
        model, data, frame = self._model, self._data, self.task.frame_id
        pin.computeJointJacobians(model, data, q)
        pose = pin.updateFramePlacement(model, data, frame)
        J6 = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        H = pose.homogeneous  # a new (4, 4) array
        if self._use_k:
            K = pin.computeFrameKinematicRegressor(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
            Y3 = K[:3] @ self._c_k  # (3, p) world columns R_P u_p
            if self._use_f:
                Y3 += H[:3, :3] @ self._c_f
        else:
            Y3 = H[:3, :3] @ self._c_f
        p, n = Y3.shape[1], self._v.size
        A = (self._skew @ J6[self._angular]).reshape(self._n_pos, 3, n)  # [k, l, j]
        B_pos = Y3.T @ A  # (k, p, n): (a_j x Y_p)_k
        B_pos *= self._moves
        pos = self._pos_index
        if self._only_position:
            Y, B, x = Y3[pos], B_pos, H[pos, 3]
        else:
            m = self.task.dim
            rows = self._pos_rows
            Y = np.zeros((m, p))
            Y[rows] = Y3[pos]
            B = np.zeros((m, p, n))
            B[rows] = B_pos
            x = np.zeros(m)
            x[rows] = H[pos, 3]
        c = x - Y @ self._phi0
        return Kinematics(x, Y, c, J6[self._jacobian_index], B, pose.copy())

    def position_regressor(self, q: np.ndarray) -> np.ndarray:
        """``Y(q)`` (m, p)."""
        return self.evaluate(q).Y

    def velocity_regressor(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``W(q, tau)`` (m, p) with ``J(q) tau = W(q, tau) phi + dc/dt``."""
        return self.evaluate(q).W(np.asarray(tau, dtype=float))
