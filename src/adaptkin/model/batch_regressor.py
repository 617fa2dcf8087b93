r"""The translation model at many configurations at once: ``x_nominal``, ``Y``, ``c`` for a log.

:class:`BatchRegressor` evaluates what :meth:`adaptkin.model.regressor.KinematicRegressor.evaluate`
gives at one configuration (``x = Y(q) phi + c(q)``, the task rows of the frame's world
position) for K configurations in numpy, chunk by chunk, without a Pinocchio call per sample:
forward kinematics along the chain from the root to the task frame,

.. math::  {}^oR_j = {}^oR_{P(j)}\, R^0_j\, R_j(\theta_j),\qquad
    {}^op_j = {}^op_{P(j)} + {}^oR_{P(j)} (t^0_j + R^0_j\, a_j d_j),

with ``(R^0_j, t^0_j)`` the joint's placement in its parent (``model.jointPlacements``),
``R_j(theta) = exp([a_j] theta)`` for a revolute or continuous joint (``theta = atan2(sin, cos)``
of its two coordinates) and ``d_j`` the displacement of a prismatic one along its axis ``a_j``
(both in the joint's frame). Then ``Y[:, r, k] = ({}^oR_{P_k} u_k)_{a_r}`` for parameter ``k``
of parent joint ``P_k`` and direction ``u_k`` (:class:`~adaptkin.model.parameters.
GeometricParameter`), ``x = {}^op_f + {}^oR_f t_F`` for the frame's placement ``F`` in its joint,
and ``c = x - Y phi_0``. Orientation rows are zero, as in the single evaluation.

The joint axes are read from Pinocchio (each chain joint's transform at probe values), and the
result is checked against :class:`~adaptkin.model.regressor.KinematicRegressor` at construction;
a chain joint of another kind (spherical, planar, mimic, ...) makes :attr:`BatchRegressor.exact`
False, and :meth:`BatchRegressor.evaluate_many` then loops over the single evaluation. The
numpy form (:meth:`BatchRegressor.evaluate_reference`) is the definition;
:meth:`BatchRegressor.evaluate_many` runs its compiled twin,
:func:`adaptkin._kernels.batch_kinematics.chain_regressor_batch` (one pass per sample, no
``(K, 3, 3)`` temporaries), which a test holds to it.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pinocchio as pin

from adaptkin._kernels.batch_kinematics import chain_regressor_batch
from adaptkin.model.chain_passes import joint_motion
from adaptkin.model.regressor import KinematicRegressor

__all__ = ["CHUNK", "BatchRegressor"]

#: Configurations evaluated together (bounds the temporary arrays: ~100 MB for 18 parameters).
CHUNK = 1 << 16

_TOLERANCE = 1e-9


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class BatchRegressor:
    """``x_nominal``, ``Y`` and ``c`` of a regressor at many configurations (module docstring).

    Args:
        regressor: The single-configuration regressor (robot, parameters, task).
    """

    def __init__(self, regressor: KinematicRegressor) -> None:
        self.regressor = regressor
        model = regressor.robot.model
        task = regressor.task
        frame = model.frames[task.frame_id]
        frame_joint = int(frame.parentJoint)
        self._chain = [int(j) for j in model.supports[frame_joint]][1:]
        self._frame = (frame.placement.rotation.copy(), frame.placement.translation.copy())
        self._joints: list[tuple[int, int, str, np.ndarray, np.ndarray, np.ndarray]] = []
        self.exact = True
        for j in self._chain:
            kind = joint_motion(model, j)
            if kind is None:
                self.exact = False
                break
            self._joints.append(kind)
        parameters = regressor.parameters.parameters
        self._parents = [int(p.parent_joint) for p in parameters]
        self._u = np.array([p.direction for p in parameters], dtype=float).reshape(-1, 3)
        self._phi0 = regressor.parameters.nominal.copy()
        rows = np.asarray(task.rows)
        self._rows = np.flatnonzero(rows < 3)
        self._axes = rows[rows < 3]
        self._m = task.dim
        if self.exact:
            self._kernel_maps()
            self.exact = self._agrees()

    def _kernel_maps(self) -> None:
        """The constants of :func:`adaptkin._kernels.batch_kinematics.chain_regressor_batch`."""
        model = self.regressor.robot.model
        position = {j: k for k, j in enumerate(self._chain)}
        position[0] = -1
        joints = self._joints
        self._maps = (
            np.array([j[0] for j in joints], dtype=np.int64),
            np.array([j[1] for j in joints], dtype=np.int64),
            np.array([0 if j[2] == "revolute" else 1 for j in joints], dtype=np.int64),
            np.array([position[int(model.parents[j])] for j in self._chain], dtype=np.int64),
            np.array([j[3] for j in joints], dtype=float).reshape(-1, 3),
            np.array([j[4] for j in joints], dtype=float).reshape(-1, 3, 3),
            np.array([j[5] for j in joints], dtype=float).reshape(-1, 3),
            self._frame[1].copy(),
            np.array([position[P] for P in self._parents], dtype=np.int64),
            np.ascontiguousarray(self._u),
            self._rows.astype(np.int64),
            self._axes.astype(np.int64),
            self._phi0,
        )

    def evaluate_compiled(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The numpy evaluation's compiled twin (one pass over the samples, no temporaries)."""
        q = np.ascontiguousarray(q, dtype=float)
        K, m, p = len(q), self._m, len(self._parents)
        x, Y, c = np.empty((K, m)), np.empty((K, m, p)), np.empty((K, m))
        chain_regressor_batch(q, *self._maps, x, Y, c)
        return x, Y, c

    def _agrees(self) -> bool:
        """The batch evaluation equals the single one at a few seeded configurations."""
        model = self.regressor.robot.model
        rng = np.random.default_rng(0)
        q = np.repeat(pin.neutral(model)[None], 3, axis=0)
        for iq, nq, *_ in self._joints:
            value = rng.uniform(-np.pi, np.pi, size=3)
            if nq == 1:
                q[:, iq] = value
            else:
                q[:, iq], q[:, iq + 1] = np.cos(value), np.sin(value)
        x, Y, c = self.evaluate_reference(q)
        x2, Y2, c2 = self.evaluate_compiled(q)
        if not (np.allclose(x, x2, atol=_TOLERANCE) and np.allclose(Y, Y2, atol=_TOLERANCE)):
            return False
        for k in range(len(q)):
            kin = self.regressor.evaluate(q[k])
            for a, b in ((x[k], kin.x_nominal), (Y[k], kin.Y), (c[k], kin.c)):
                if not np.allclose(a, b, rtol=0.0, atol=_TOLERANCE):
                    return False
        return True

    def evaluate_reference(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        K = len(q)
        R = {0: np.broadcast_to(np.eye(3), (K, 3, 3))}
        p = {0: np.zeros((K, 3))}
        model = self.regressor.robot.model
        for j, (iq, nq, kind, axis, R0, t0) in zip(self._chain, self._joints, strict=True):
            parent = int(model.parents[j])
            R_parent, p_parent = R[parent], p[parent]
            value = q[:, iq] if nq == 1 else np.arctan2(q[:, iq + 1], q[:, iq])
            offset = t0[None, :].repeat(K, axis=0)
            if kind == "revolute":
                A = _skew(axis)
                s, c = np.sin(value)[:, None, None], np.cos(value)[:, None, None]
                Rj = np.eye(3)[None] + s * A[None] + (1.0 - c) * (A @ A)[None]
                R_local = R0[None] @ Rj
            else:
                R_local = np.broadcast_to(R0, (K, 3, 3))
                offset = offset + value[:, None] * (R0 @ axis)[None, :]
            R[j] = R_parent @ R_local
            p[j] = p_parent + np.einsum("kab,kb->ka", R_parent, offset)
        last = self._chain[-1] if self._chain else 0
        F_R, F_t = self._frame
        world = p[last] + np.einsum("kab,b->ka", R[last], F_t)
        x = np.zeros((K, self._m))
        x[:, self._rows] = world[:, self._axes]
        Y = np.zeros((K, self._m, len(self._parents)))
        for k, (P, u) in enumerate(zip(self._parents, self._u, strict=True)):
            Y[:, self._rows, k] = (R[P] @ u)[:, self._axes]
        c = x - Y @ self._phi0
        return x, Y, c

    def chunks(self, q: np.ndarray) -> Iterator[tuple[slice, np.ndarray, np.ndarray, np.ndarray]]:
        """``(rows, x_nominal, Y, c)`` for consecutive chunks of :data:`CHUNK` configurations of
        ``q`` (K, nq)."""
        q = np.asarray(q, dtype=float)
        for start in range(0, len(q), CHUNK):
            rows = slice(start, min(start + CHUNK, len(q)))
            yield (rows, *self.evaluate_many(q[rows]))

    def evaluate_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x_nominal`` (K, m), ``Y`` (K, m, p), ``c`` (K, m) at configurations ``q`` (K, nq)."""
        q = np.asarray(q, dtype=float)
        if self.exact:
            return self.evaluate_compiled(q)
        K, m, p = len(q), self._m, len(self._parents)
        x, Y, c = np.empty((K, m)), np.empty((K, m, p)), np.empty((K, m))
        for k in range(K):
            kin = self.regressor.evaluate(q[k])
            x[k], Y[k], c[k] = kin.x_nominal, kin.Y, kin.c
        return x, Y, c
