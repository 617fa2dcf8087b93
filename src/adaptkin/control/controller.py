r"""Adaptive kinematic controller with integral concurrent learning (the paper, Sec. III).

The controller is the estimator (:mod:`adaptkin.estimation.estimator`) plus control law (6).
Call :meth:`AdaptiveController.step` once per control period with the time, the measured joint
positions and task vector, and the desired trajectory sample; it returns the joint-velocity
command and keeps the estimate.

Equations (paper numbering):

* tracking error (4): ``e = x_d - x`` [m]; orientation rows ``e_R = log3(R_d R^T)`` [rad];
* control law (6): ``tau = Jhat^-1 (xd_dot + K_e e)`` [rad/s], with
  ``Jhat = J(q; phihat) = J(q; phi_0) + sum_p (phihat - phi_0)_p B_p(q)`` (eq. (7));
* window integrals (12)-(13) from positions only:
  ``X_i = (x - c)(t_i) - (x - c)(t_i - dt_w)``, ``W_i = Y(q(t_i)) - Y(q(t_i - dt_w))``, so
  ``X_i = W_i phi`` exactly;
* update law (11) with the sign under which the Lyapunov derivative (19) holds (the printed
  sign of the learning term makes the estimate diverge; docs/method.md):
  ``phihat_dot = -Gamma W^T e + k_cl Gamma sum_i W_i^T (X_i - W_i phihat)``.

Discretisation: the learning term is linear in ``phihat`` and stiff (rate
``k_cl Gamma lambda_max(S)`` can exceed 1e4 1/s), so it is stepped implicitly,
``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``, stable for any gain;
then ``phihat+`` is projected onto the bounds (footnote 3). A damped inverse guards the control
law when the smallest singular value of ``Jhat`` falls below a threshold.

The step is one compiled call (:func:`adaptkin._kernels.step.controller_step`, whose docstring
lists which function computes which equation) on the typed state
:class:`adaptkin._kernels.state.ControllerArrays`. No file I/O: a recording loop hands its
samples to :class:`adaptkin.io.logs.LogWriter`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin

from adaptkin._kernels import step as K
from adaptkin._kernels.linalg import smallest_singular_value
from adaptkin._kernels.state import ControllerArrays, ControllerState, controller_struct
from adaptkin._kernels.step import step_entry_point
from adaptkin.checks import as_vector
from adaptkin.control import inputs
from adaptkin.control.inputs import (
    as_floats,
    full_configuration,
    raise_for_status,
    rotations,
    task_vector,
)
from adaptkin.control.settings import ControllerSettings, settings_from_json
from adaptkin.control.state import SavedState
from adaptkin.estimation.estimator import Estimator
from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.robust import ResidualGate
from adaptkin.exceptions import InvalidArgument, StateFileError
from adaptkin.io.state_file import read_state_file
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor, Kinematics
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["AdaptiveController", "ControllerSettings"]


_ndarray, _float64, _SHAPE_3x3 = np.ndarray, np.dtype(np.float64), (3, 3)


class AdaptiveController(SavedState):
    """Streaming adaptive kinematic controller and estimator (saved and restored bit for bit:
    :class:`adaptkin.control.state.SavedState`).

    Args:
        robot: The nominal robot: the structure, and ``phi_0`` at which regressors are expanded.
        parameters: The selected parameters (built on ``robot``).
        task: Square task (frame, axes, active joints), or redundant (more joints than axes:
            law (6) on the damped pseudo-inverse, :func:`adaptkin.control.law.redundant_solve`).
        settings: Gains and choices.
        phi_initial: Initial estimate (p,) [m]; default: the nominal values.

    Raises:
        InvalidArgument: The task is not square, or a gain, bound or the initial estimate is
            invalid.
    """

    def __init__(
        self,
        robot: Robot,
        parameters: ParameterSet,
        task: Task,
        settings: ControllerSettings | None = None,
        phi_initial: object = None,
    ) -> None:
        self.robot, self.parameters, self.task = robot, parameters, task
        self.settings = settings = settings or ControllerSettings()
        m, n = task.dim, task.n_joints
        if n < m:
            raise InvalidArgument("task", f"law (6) needs n >= m joints, got {m} axes, {n} joints")
        self._redundant = n > m
        self.regressor = KinematicRegressor(robot, parameters, task)
        initial = parameters.nominal if phi_initial is None else phi_initial
        rows = np.array(task.rows, dtype=np.int64)
        self._position_rows = np.flatnonzero(rows < 3).astype(np.int64)
        self.estimator = Estimator(
            settings.estimator(), parameters.check(initial, "phi_initial"), m,
            self._position_rows,
        )  # fmt: skip
        self._control_gain = as_vector(settings.control_gain, m, "control_gain")
        self._velocity_limit = (
            None
            if settings.max_joint_velocity is None
            else as_vector(settings.max_joint_velocity, n, "max_joint_velocity")
        )
        self._nq = robot.model.nq
        self._q_shape, self._task_shape = (self._nq,), (m,)
        self._has_orientation = bool(np.any(rows >= 3))
        self._eye3, self._nan_x = np.eye(3), np.full(m, np.nan)
        self._pinocchio_pass = self.regressor.pinocchio_pass
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to :attr:`phi_initial`, empty information."""
        self.estimator.reset()
        task, s = self.task, self.settings
        m, n, p = task.dim, task.n_joints, len(self.parameters)
        arrays = ControllerArrays.allocate(self.estimator.arrays, m, n, p)
        maps = self.regressor.maps
        arrays.kcol[:], arrays.u[:], arrays.moves[:] = maps.kcol, maps.u, maps.moves
        arrays.task_rows[:], arrays.task_vcols[:], arrays.phi0[:] = maps.rows, maps.vcols, maps.phi0
        rows = np.asarray(maps.rows)
        arrays.orientation_rows = np.flatnonzero(rows >= 3).astype(np.int64)
        arrays.orientation_axes = (rows[arrays.orientation_rows] - 3).astype(np.int64)
        arrays.position_rows = self._position_rows.copy()
        arrays.control_gain[:] = self._control_gain
        config = arrays.config[0]
        config["singular_threshold"] = s.singular_threshold
        config["max_damping"] = s.max_damping
        if self._velocity_limit is not None:
            arrays.max_joint_velocity[:] = self._velocity_limit
            config["has_velocity_limit"] = 1
        arrays.clock[0]["sigma_min"] = np.nan
        self.arrays = arrays
        self.rebuild_kernel_state()
        self._pose: pin.SE3 | None = None

    # ------------------------------------------------------------- reading the state
    @property
    def phi_hat(self) -> np.ndarray:
        """The estimate ``phihat`` (p,) [m] (a copy)."""
        return self.estimator.phi_hat

    @phi_hat.setter
    def phi_hat(self, value: np.ndarray) -> None:
        self.estimator.arrays.phi[:] = self.parameters.check(value, "phi_hat")

    @property
    def phi_initial(self) -> np.ndarray:
        """The estimate ``phihat(0)`` (p,) [m] that :meth:`reset` returns to (a copy)."""
        return self.estimator.phi_initial

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds (p,) of the projection (a copy)."""
        return self.estimator.lower

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds (p,) of the projection (a copy)."""
        return self.estimator.upper

    @property
    def control_gain(self) -> np.ndarray:
        """``K_e`` (m,) [1/s] (a copy)."""
        return self._control_gain.copy()

    @property
    def adaptation_gain(self) -> np.ndarray:
        """``Gamma`` (p,) (a copy)."""
        return self.estimator.arrays.gamma.copy()

    @property
    def stack(self) -> HistoryStack | InformationSum:
        """The estimator's information: the history stack or the information sum."""
        return self.estimator.information

    @property
    def gate(self) -> ResidualGate | None:
        """The estimator's outlier gate, or None when off."""
        return self.estimator.gate

    @property
    def last_error(self) -> np.ndarray:
        """Tracking error ``e`` (m,) of the last measured sample [m, rad] (a copy)."""
        return self.arrays.error.copy()

    @property
    def last_sigma_min(self) -> float:
        """Smallest singular value of ``Jhat`` at the last step (NaN before the first).

        The step computes it only when ``1 / ||Jhat^-1||_F`` does not already prove it above
        ``singular_threshold``; otherwise it is computed here, when read (Jacobi on the step's
        ``Jhat``, about 2 us), and kept.
        """
        clock = self.arrays.clock[0]
        if not clock["sigma_known"] and clock["has_t"]:
            clock["sigma_min"] = smallest_singular_value(self.arrays.Jhat, self.arrays.scratch_svd)
            clock["sigma_known"] = 1
        return float(clock["sigma_min"])

    @property
    def last_clipped(self) -> bool:
        """Whether the last command was clipped to ``max_joint_velocity``."""
        return bool(self.arrays.clock[0]["clipped"])

    @property
    def missing_count(self) -> int:
        """Samples stepped without a measurement."""
        return int(self.arrays.clock[0]["missing"])

    @property
    def offered_count(self) -> int:
        """Points offered to the information so far: windows that passed the outlier gate and
        absolute points, before the excitation test."""
        return self.estimator.offered_count

    @property
    def last_t(self) -> float | None:
        """Time [s] of the last step, None before the first."""
        clock = self.arrays.clock[0]
        return float(clock["last_t"]) if clock["has_t"] else None

    @property
    def kinematics(self) -> Kinematics | None:
        """Regressors and nominal Jacobian of the last step (copies), None before the first."""
        if self._pose is None:
            return None
        a = self.arrays
        return Kinematics(
            a.x_nominal.copy(), a.Y.copy(), a.c.copy(), a.J.copy(), a.B.copy(), self._pose.copy()
        )

    @property
    def kernel_state(self) -> ControllerState:
        """The compiled step's view of :attr:`arrays` (for benchmarks that call its parts)."""
        return self._struct

    def grow_window_ring(self) -> None:
        """Double the rows of the window ring (the step does it when a window outgrows it)."""
        self.estimator.grow_ring()
        self.rebuild_kernel_state()

    def rebuild_kernel_state(self) -> ControllerState:
        """Rebuild :attr:`kernel_state` after an array of the state was replaced (ring growth)."""
        self._struct = controller_struct(self.arrays)
        self._step = step_entry_point(self._struct)
        return self._struct

    def configuration(self, q: object) -> np.ndarray:
        """Full configuration (nq,) from active-joint (n,) or full (nq,) positions."""
        return full_configuration(self.task, self._nq, q)

    # -------------------------------------------------------------------- step
    def step(
        self,
        t: float,
        q: object,
        x: object,
        x_desired: object,
        xd_dot: object,
        rotation: object = None,
        rotation_desired: object = None,
        null_velocity: object = None,
    ) -> np.ndarray:
        """Advance the estimator to time ``t`` and return the joint-velocity command.

        Sample times may be irregular. A missing measurement (``x`` None or holding NaN) is
        not an error: the sample is neither recorded in a window nor used to update the
        estimate, and the command uses the estimated model's prediction
        ``x_hat = Y(q) phihat + c(q)`` in place of ``x``. The next measured sample then steps the
        learning term over the whole time since the last update, without a tracking term for
        that interval. Every argument is validated before any state changes, so an
        :class:`InvalidArgument` leaves the controller exactly as it was. Besides the Pinocchio
        calls of :meth:`KinematicRegressor.pinocchio_pass`, the step is one compiled call
        (:func:`adaptkin._kernels.step.controller_step`).

        Args:
            t: Time [s], strictly increasing between calls.
            q: Measured joint positions: active joints (n,) or full configuration (nq,) [rad, m].
            x: Measured task-frame position (m,) [m] on the task axes, or None if missing.
            x_desired: Desired position (m,) [m].
            xd_dot: Desired velocity (m,) [m/s]; on orientation rows the desired world angular
                velocity ``omega_d`` [rad/s].
            rotation: Measured orientation (3, 3) of the task frame in the world; needed when
                the task has orientation axes (their entries of ``x`` and ``x_desired`` are then
                ignored).
            rotation_desired: Desired orientation (3, 3); needed with ``rotation``.
            null_velocity: Redundant tasks: ``z`` (n,) [rad/s], whose null-space part
                ``(I - J^+ J) z`` is added (default zero: the minimum-norm command).

        Returns:
            ``tau`` (n,) [rad/s], the command of law (6), to hold until the next call.

        Raises:
            InvalidArgument: Non-finite or non-increasing ``t``, non-finite ``q``, infinite ``x``,
                non-finite desired sample, a rotation that is not one (non-finite, not
                orthonormal within :data:`adaptkin._kernels.step.ROTATION_TOLERANCE`, or a
                reflection), or a wrong shape.
        """
        try:
            t = float(t)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InvalidArgument("t", f"time must be a number, got {t!r}") from None
        if not math.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        # shapes here (inline: the hot path), values in the kernel; float64 arrays as they are
        if not (type(q) is _ndarray and q.dtype is _float64):
            q = as_floats(q, "q")
        q_full = q if q.shape == self._q_shape else self.configuration(q)  # type: ignore[union-attr]
        shape = self._task_shape
        if x is None:
            x_measured = self._nan_x
        else:
            x_measured = x if type(x) is _ndarray and x.dtype is _float64 else as_floats(x, "x")
            if x_measured.shape != shape:
                task_vector(self.task, x, "x")
        if not (type(x_desired) is _ndarray and x_desired.dtype is _float64):
            x_desired = as_floats(x_desired, "x_desired")
        if x_desired.shape != shape:  # type: ignore[union-attr]
            task_vector(self.task, x_desired, "x_desired")
        if not (type(xd_dot) is _ndarray and xd_dot.dtype is _float64):
            xd_dot = as_floats(xd_dot, "xd_dot")
        if xd_dot.shape != shape:  # type: ignore[union-attr]
            task_vector(self.task, xd_dot, "xd_dot")
        if self._has_orientation:
            if not (
                type(rotation) is _ndarray
                and type(rotation_desired) is _ndarray
                and rotation.shape == _SHAPE_3x3
                and rotation_desired.shape == _SHAPE_3x3
                and rotation.dtype is _float64
                and rotation_desired.dtype is _float64
            ):
                rotation, rotation_desired = rotations(self.task, rotation, rotation_desired)
            R, R_d = cast(np.ndarray, rotation), cast(np.ndarray, rotation_desired)
        else:
            R = R_d = self._eye3
        if self._redundant or null_velocity is not None:
            inputs.null_space_velocity(self.task, null_velocity, self.arrays.scratch_null)
        pose, J6, Kr = self._pinocchio_pass(q_full)
        H = pose.homogeneous
        status = self._step(self._struct, t, q_full, J6, Kr, H, x_measured, x_desired, xd_dot,
                            R, R_d)  # fmt: skip
        while status == K.NEED_GROW:  # more samples in a window than ring rows: grow, redo
            self.grow_window_ring()
            status = self._step(self._struct, t, q_full, J6, Kr, H, x_measured, x_desired,
                                xd_dot, R, R_d)  # fmt: skip
        if status > K.OK_MISSING:
            raise_for_status(status, t, self.last_t, q_full, x_measured, x_desired, xd_dot, R, R_d)  # type: ignore[arg-type]  # noqa: E501
        self._pose = pose
        return self.arrays.tau.copy()

    def estimated_robot(self) -> Robot:
        """A copy of the nominal robot with the current estimate written into it."""
        return self.parameters.apply(self.robot, self.phi_hat)

    def lyapunov(self, e: np.ndarray, phi_true: np.ndarray) -> float:
        """``V = 1/2 e^T e + 1/2 phi_tilde^T Gamma^-1 phi_tilde``, eq. (16)."""
        phi_tilde = phi_true - self.phi_hat
        return float(0.5 * e @ e + 0.5 * phi_tilde @ (phi_tilde / self.adaptation_gain))

    # ----------------------------------------------------------------- state
    @classmethod
    def load(
        cls, path: str | Path, robot: Robot, parameters: ParameterSet, task: Task
    ) -> AdaptiveController:
        """Rebuild a controller saved with :meth:`save` (settings are taken from the file).

        Args:
            path: The ``.npz`` written by :meth:`save`.
            robot, parameters, task: The same nominal robot, parameter selection and task.

        Raises:
            StateFileError: The file cannot be read or is not a saved controller state (missing
                keys, unreadable settings).
            InvalidArgument: It belongs to another robot, task, selection or settings.
        """
        state = read_state_file(path, required=("format", "settings"))
        try:
            settings = settings_from_json(str(state["settings"]))
        except (ValueError, TypeError) as error:  # InvalidArgument is a ValueError
            raise StateFileError(str(path), f"unreadable settings ({error})") from None
        initial = np.asarray(state.get("estimator.phi_initial", parameters.nominal), dtype=float)
        controller = cls(robot, parameters, task, settings, initial)
        controller.load_state_dict(state)
        return controller
