r"""Adaptive kinematic controller with integral concurrent learning (the paper, Sec. III).

The controller is a streaming object: call :meth:`AdaptiveController.step` once per control
period with the time, the measured joint positions and task-frame position, and the desired
trajectory sample; it returns the joint-velocity command and keeps the estimate and the stack.

Equations (paper numbering):

* tracking error (4): ``e = x_d - x`` [m];
* control law (6): ``tau = Jhat^-1 (xd_dot + K_e e)`` [rad/s], with
  ``Jhat = J(q; phihat) = J(q; phi_0) + sum_p (phihat - phi_0)_p B_p(q)`` (eq. (7));
* window integrals (12)-(13) from positions only:
  ``X_i = (x(t_i) - c(q(t_i))) - (x(t_i - dt_w) - c(q(t_i - dt_w)))`` and
  ``W_i = Y(q(t_i)) - Y(q(t_i - dt_w))``, so ``X_i = W_i phi`` exactly;
* update law (11) with the sign under which the Lyapunov derivative (19) holds (see NOTES):
  ``phihat_dot = -Gamma W^T e + k_cl Gamma sum_i W_i^T (X_i - W_i phihat)``.

Discretisation: the learning term is linear in ``phihat`` and stiff (rate
``k_cl Gamma lambda_max(S)`` can exceed 1e4 1/s), so it is stepped implicitly,
``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``,
stable for any gain; then ``phihat+`` is projected onto the bounds (footnote 3). A damped inverse
guards the control law when the smallest singular value of ``Jhat`` falls below a threshold.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin

from adaptkin._kernels import step as K
from adaptkin._kernels.linalg import smallest_singular_value
from adaptkin._kernels.step import Layout, controller_step
from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.laws import (
    ImplicitUpdate,
    damped_solve,
    orientation_error,
    update_law_step,
)
from adaptkin.estimation.robust import GateSettings, ResidualGate
from adaptkin.estimation.windows import Sample, WindowBuffer
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import LogWriter
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor, Kinematics
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "DEFAULT_BOUND_HALF_WIDTH",
    "AdaptiveController",
    "ControllerSettings",
    # the laws, as plain functions (adaptkin.estimation.laws), here too for existing imports
    "ImplicitUpdate",
    "damped_solve",
    "orientation_error",
    "update_law_step",
]

#: Half-width [m] of the default bounds around the initial estimate.
DEFAULT_BOUND_HALF_WIDTH = 0.2


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and choices of the controller and update law.

    Defaults are the paper's gains (Sec. V) and adaptkin's choices for what the paper leaves open.

    Attributes:
        control_gain: ``K_e`` [1/s], scalar or one value per task axis. Paper: 1.5.
        adaptation_gain: ``Gamma`` [m^2/(m s)] = [m/s] per unit of ``W^T e``, scalar or one per
            parameter. Paper: 0.5.
        learning_gain: ``k_cl``. Paper: 1e4.
        stack_size: History stack size N. Paper: 20.
        window: Integration window ``dt_w`` of eqs. (12)-(13) [s]. Not in the paper; 0.01 s.
        record_interval: Time between offers of a new window to the stack [s]; 0 offers every
            sample. Not in the paper; 0.01 s.
        min_excitation: Smallest ``||W_i||_F`` recorded (rejects windows without motion).
        bounds: ``(lower, upper)`` arrays (p,) [m] for the projection of footnote 3, or None for
            ``initial +- DEFAULT_BOUND_HALF_WIDTH``.
        singular_threshold: Below this smallest singular value of ``Jhat`` the inverse is damped.
        max_damping: Damping ``lambda`` [same units as Jhat] reached when ``Jhat`` is singular.
        max_joint_velocity: Optional symmetric limit on ``tau`` [rad/s], scalar or (n,). Windows
            are built from measured positions only, so they stay exact while ``tau`` is clipped.
        absolute_points: Also offer absolute-position points ``(Y(q_i), x_i - c(q_i))`` to the
            stack, every ``record_interval``, besides the windows. They satisfy
            ``X_i = W_i phi`` like the windows but also see the base translation, which window
            differences cannot (:mod:`adaptkin.calibration.identifiability`). Not in the paper; off
            by default
            (the paper preset), on for arms (:func:`adaptkin.arms.setup.arm_experiment`).
        max_window_ratio: A window whose actual length exceeds ``max_window_ratio * window``
            (after a gap in the samples or missing measurements) is not recorded.
        outlier_ratio: If set, windows are screened by
        :class:`adaptkin.estimation.robust.ResidualGate`
            with this ratio before being offered to the stack (robust rule); None: off.
        information: ``"stack"``: the paper's history stack of ``stack_size`` points
            (:class:`adaptkin.estimation.history_stack.HistoryStack`); ``"sum"``: every offered
            point is
            summed and none forgotten (:class:`adaptkin.estimation.history_stack.InformationSum`),
            so the
            learning term pulls towards the least-squares estimate over all data (use with
            ``record_interval=0`` to offer every sample; docs/performance.md).
    """

    control_gain: float | Sequence[float] = 1.5
    adaptation_gain: float | Sequence[float] = 0.5
    learning_gain: float = 1e4
    stack_size: int = 20
    window: float = 0.01
    record_interval: float = 0.01
    min_excitation: float = 1e-3
    bounds: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray] | None = None
    singular_threshold: float = 1e-3
    max_damping: float = 1e-2
    max_joint_velocity: float | Sequence[float] | None = None
    absolute_points: bool = False
    max_window_ratio: float = 3.0
    outlier_ratio: float | None = None
    information: str = "stack"

    def __post_init__(self) -> None:
        if self.information not in ("stack", "sum"):
            raise InvalidArgument(
                "information", f"must be 'stack' or 'sum', got {self.information!r}"
            )
        for name in (
            "learning_gain",
            "window",
            "record_interval",
            "singular_threshold",
            "min_excitation",
            "max_damping",
            "max_window_ratio",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.window <= 0:
            raise InvalidArgument("window", f"must be > 0 s, got {self.window}")
        if not self.max_window_ratio >= 1:
            raise InvalidArgument("max_window_ratio", f"must be >= 1, got {self.max_window_ratio}")
        if int(self.stack_size) < 1:
            raise InvalidArgument("stack_size", f"must be >= 1, got {self.stack_size}")
        if self.outlier_ratio is not None and not (
            np.isfinite(self.outlier_ratio) and self.outlier_ratio > 1
        ):
            raise InvalidArgument(
                "outlier_ratio",
                f"must be None (off) or a finite ratio > 1, got {self.outlier_ratio}",
            )


#: Names of the controller's buffer views that make up a stack / an information sum.
_STACK_ARRAYS = {
    "W": "st_W", "X": "st_X", "times": "st_t", "gram": "st_gram", "moment": "st_mom",
    "S": "S", "b": "b", "v": "v", "wv2": "wv2", "sf": "sf", "si": "si", "work": "w_stack",
}  # fmt: skip
_SUM_ARRAYS = {"S": "S", "b": "b", "sf": "sf", "si": "si"}
#: Buffer blocks saved so that a restored controller continues bit for bit: the stack's bound
#: vector and counters, the update law's cached operator.
_KERNEL_STATE = ("si", "sf", "v", "A", "cu", "G", "ui", "uf")


_ndarray, _float64, _SHAPE_3x3 = np.ndarray, np.dtype(np.float64), (3, 3)


def _named(views: dict[str, np.ndarray], names: dict[str, str]) -> dict[str, np.ndarray]:
    return {key: views[name] for key, name in names.items()}


def _vector(
    value: float | Sequence[float] | np.ndarray, size: int, name: str, positive: bool = True
) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise InvalidArgument(name, f"expected a scalar or {size} values, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or (positive and np.any(array <= 0)):
        raise InvalidArgument(name, f"must be finite{' and > 0' if positive else ''}: {array}")
    return array


@dataclass
class AdaptiveController:
    """Streaming adaptive kinematic controller and estimator.

    Args:
        robot: The nominal robot: the structure, and ``phi_0`` at which regressors are expanded.
        parameters: The selected parameters (built on ``robot``).
        task: Square task (frame, axes, active joints).
        settings: Gains and choices.
        phi_initial: Initial estimate (p,) [m]; default: the nominal values.
    """

    robot: Robot
    parameters: ParameterSet
    task: Task
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    phi_initial: np.ndarray | None = None

    def __post_init__(self) -> None:
        m, n, p = self.task.dim, self.task.n_joints, len(self.parameters)
        if m != n:
            raise InvalidArgument("task", f"control law (6) needs a square task, got {m} x {n}")
        self.regressor = KinematicRegressor(self.robot, self.parameters, self.task)
        phi0 = self.parameters.nominal
        initial = phi0 if self.phi_initial is None else self.phi_initial
        self.phi_initial = self.parameters.check(initial, "phi_initial").copy()
        self._phi_initial: np.ndarray = self.phi_initial
        s = self.settings
        self.control_gain = _vector(s.control_gain, m, "control_gain")
        self.adaptation_gain = _vector(s.adaptation_gain, p, "adaptation_gain")
        if s.bounds is None:
            lower = self.phi_initial - DEFAULT_BOUND_HALF_WIDTH
            upper = self.phi_initial + DEFAULT_BOUND_HALF_WIDTH
        else:
            lower = _vector(s.bounds[0], p, "bounds[0]", positive=False)
            upper = _vector(s.bounds[1], p, "bounds[1]", positive=False)
            if np.any(lower > upper):
                raise InvalidArgument("bounds", f"lower > upper: {lower} > {upper}")
        self.lower, self.upper = lower, upper
        if np.any(self.phi_initial < lower) or np.any(self.phi_initial > upper):
            raise InvalidArgument(
                "phi_initial", f"{self.phi_initial} is outside the bounds [{lower}, {upper}]"
            )
        rows = np.array(self.task.rows, dtype=int)
        self._orientation_rows = np.flatnonzero(rows >= 3)
        self._orientation_axes = rows[self._orientation_rows] - 3
        self.max_joint_velocity = (
            None
            if s.max_joint_velocity is None
            else _vector(s.max_joint_velocity, n, "max_joint_velocity")
        )
        self._phi0 = np.array(self.parameters.nominal)
        self._nq = self.robot.model.nq
        self._q_shape = (self._nq,)
        self._task_shape = (m,)
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to ``phi_initial``, empty stack.

        All state lives in two buffers (:class:`adaptkin._kernels.step.Layout`) that the fused
        step kernel reads and writes; ``stack``, the window buffer and the gate are views of
        them.
        """
        m, p, n = self.task.dim, len(self.parameters), self.task.n_joints
        s = self.settings
        info_sum = s.information == "sum"
        gate_settings = None if s.outlier_ratio is None else GateSettings(ratio=s.outlier_ratio)
        memory = 1 if gate_settings is None else gate_settings.memory
        layout = Layout(m, p, n, 0 if info_sum else s.stack_size, len(self._orientation_rows),
                        memory)  # fmt: skip
        self._f, self._i, views = layout.allocate()
        self._views = views
        reg = self.regressor
        views["ke"][:] = self.control_gain
        views["gamma"][:] = self.adaptation_gain
        views["lower"][:] = self.lower
        views["upper"][:] = self.upper
        views["phi0"][:] = self._phi0
        views["u"][:] = reg._u_local
        views["moves"][:] = reg._moves
        views["rows"][:] = self.task.rows
        views["vcols"][:] = self.task.v_indices
        views["kcol"][:] = reg._kcol
        views["ori_rows"][:] = self._orientation_rows
        views["ori_axes"][:] = self._orientation_axes
        views["pos_rows"][:] = np.flatnonzero(np.array(self.task.rows) < 3)
        views["phi"][:] = self._phi_initial
        views["ui"][:] = [-1, 0]
        scal, iscal = views["scal"], views["iscal"]
        scal[K.SC_KCL] = s.learning_gain
        scal[K.SC_WINDOW] = s.window
        scal[K.SC_RECORD] = s.record_interval
        scal[K.SC_MAXRATIO] = s.max_window_ratio
        scal[K.SC_MINEXC2] = s.min_excitation**2
        scal[K.SC_THRESH] = s.singular_threshold
        scal[K.SC_MAXDAMP] = s.max_damping
        scal[K.SC_SIGMA] = np.nan
        iscal[[K.IS_M, K.IS_P, K.IS_N]] = m, p, n
        iscal[K.IS_INFO_SUM] = int(info_sum)
        iscal[K.IS_ABSOLUTE] = int(s.absolute_points)
        if self.max_joint_velocity is not None:
            views["vmax"][:] = self.max_joint_velocity
            iscal[K.IS_HAS_VMAX] = 1
        self.stack: HistoryStack | InformationSum = (
            InformationSum(
                p, m, s.min_excitation, _named(views, _SUM_ARRAYS), rows=views["pos_rows"]
            )
            if info_sum
            else HistoryStack(
                s.stack_size,
                p,
                m,
                s.min_excitation,
                _named(views, _STACK_ARRAYS),
                rows=views["pos_rows"],
            )
        )
        self._windows = WindowBuffer(
            s.window, s.record_interval, s.max_window_ratio, m, p,
            arrays={"wi": views["wi"], "wf": views["wf"]},
        )  # fmt: skip
        self.gate = None
        if gate_settings is not None:
            self.gate = ResidualGate(
                gate_settings, arrays={"residuals": views["gate_r"], "counts": views["gi"]}
            )
            iscal[K.IS_GATE_ON] = 1
            iscal[K.IS_GATE_WARMUP] = gate_settings.warmup
            scal[K.SC_GATE_RATIO] = gate_settings.ratio
            scal[K.SC_GATE_FLOOR] = gate_settings.floor
        if not hasattr(self, "recorder"):
            self.recorder: LogWriter | None = None
        self._pose: pin.SE3 | None = None
        self._q_last: np.ndarray | None = None
        self._eye3 = np.eye(3)
        self._nan_x = np.full(m, np.nan)
        self._tau = views["tau"]
        self._has_orientation = bool(self._orientation_rows.size)
        self._pinocchio_pass = reg.pinocchio_pass

    # ------------------------------------------------------------- the state, as views
    @property
    def phi_hat(self) -> np.ndarray:
        """The estimate ``phihat`` (p,) [m] (a copy)."""
        return self._views["phi"].copy()

    @phi_hat.setter
    def phi_hat(self, value: np.ndarray) -> None:
        self._views["phi"][:] = self.parameters.check(value, "phi_hat")

    @property
    def last_error(self) -> np.ndarray:
        """Tracking error ``e`` (m,) of the last measured sample [m, rad] (a copy)."""
        return self._views["error"].copy()

    @property
    def last_sigma_min(self) -> float:
        """Smallest singular value of ``Jhat`` at the last step (NaN before the first).

        The step itself computes it only when ``1 / ||Jhat^-1||_F`` does not already prove it
        above ``singular_threshold``; otherwise it is computed here, when read (Jacobi on the
        step's ``Jhat``, about 2 us), and kept.
        """
        scal, iscal = self._views["scal"], self._views["iscal"]
        if not iscal[K.IS_SIGMA_KNOWN] and iscal[K.IS_HAS_T]:
            scal[K.SC_SIGMA] = smallest_singular_value(self._views["w_Jhat"], self._views["w_svd"])
            iscal[K.IS_SIGMA_KNOWN] = 1
        return float(scal[K.SC_SIGMA])

    @property
    def last_clipped(self) -> bool:
        """Whether the last command was clipped to ``max_joint_velocity``."""
        return bool(self._views["iscal"][K.IS_CLIPPED])

    @property
    def missing_count(self) -> int:
        """Samples stepped without a measurement."""
        return int(self._views["iscal"][K.IS_MISSING])

    @property
    def offered_count(self) -> int:
        """Points offered to the stack (or sum) so far: windows that passed the outlier gate and
        absolute points, before the excitation test."""
        return int(self._views["iscal"][K.IS_OFFERS])

    @property
    def _last_t(self) -> float | None:
        has = self._views["iscal"][K.IS_HAS_T]
        return float(self._views["scal"][K.SC_LAST_T]) if has else None

    @property
    def _last_update_t(self) -> float | None:
        has = self._views["iscal"][K.IS_HAS_UPDATE]
        return float(self._views["scal"][K.SC_LAST_UPDATE_T]) if has else None

    @property
    def kinematics(self) -> Kinematics | None:
        """Regressors and nominal Jacobian of the last step (copies), None before the first."""
        if self._pose is None:
            return None
        v = self._views
        return Kinematics(
            v["x_nom"].copy(), v["Y"].copy(), v["c"].copy(), v["J"].copy(), v["B"].copy(),
            self._pose.copy(),
        )  # fmt: skip

    @property
    def initial_estimate(self) -> np.ndarray:
        """The estimate ``phihat(0)`` (p,) [m] that :meth:`reset` returns to (a copy)."""
        return self._phi_initial.copy()

    # ----------------------------------------------------------------- helpers
    def configuration(self, q: object) -> np.ndarray:
        """Full configuration (nq,) from active-joint (n,) or full (nq,) positions."""
        array = np.asarray(q, dtype=float)
        nq = self._nq
        if array.shape == (nq,):
            full = array
        elif array.shape == (self.task.n_joints,):
            full = self.task.configuration(array)
        else:
            raise InvalidArgument(
                "q",
                f"expected {self.task.n_joints} active or {nq} joint positions, "
                f"got shape {array.shape}",
            )
        return full

    def _task_vector(self, value: object, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape != self._task_shape:
            raise InvalidArgument(
                name,
                f"expected {self.task.dim} values ({','.join(self.task.axes)}), "
                f"got shape {array.shape}",
            )
        return array

    def _rotations(self, rotation: object, rotation_desired: object) -> tuple[np.ndarray, ...]:
        """The measured and desired rotations (3, 3), shape-checked (no state change)."""
        if rotation is None or rotation_desired is None:
            raise InvalidArgument(
                "rotation",
                f"task axes {','.join(self.task.axes)} include orientation: pass the measured "
                "and desired rotations (3, 3)",
            )
        R, R_d = np.asarray(rotation, dtype=float), np.asarray(rotation_desired, dtype=float)
        if R.shape != (3, 3) or R_d.shape != (3, 3):
            raise InvalidArgument(
                "rotation", f"expected (3, 3) matrices, got {R.shape} and {R_d.shape}"
            )
        return R, R_d

    def _raise(self, status: int, t: float, q: np.ndarray, x: np.ndarray, xd: np.ndarray,
               xd_dot: np.ndarray) -> None:  # fmt: skip
        """The :class:`InvalidArgument` for a kernel's error status (nothing has changed)."""
        if status == K.ERR_TIME:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        if status == K.ERR_Q:
            raise InvalidArgument("q", f"non-finite joint positions: {q}")
        if status == K.ERR_X_INFINITE:
            raise InvalidArgument("x", f"infinite measurement (use NaN for missing): {x}")
        if status == K.ERR_XD:
            raise InvalidArgument("x_desired", f"non-finite entries: {xd}")
        if status == K.ERR_XD_DOT:
            raise InvalidArgument("xd_dot", f"non-finite entries: {xd_dot}")
        if status == K.ERR_ROTATION:
            raise InvalidArgument("rotation", "non-finite rotation matrix")
        raise AssertionError(f"unknown step status {status}")  # pragma: no cover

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
    ) -> np.ndarray:
        """Advance the estimator to time ``t`` and return the joint-velocity command.

        Sample times may be irregular. A missing measurement (``x`` None or holding NaN) is
        not an error: the sample is neither recorded in a window nor used to update the
        estimate, and the command uses the estimated model's prediction
        ``x_hat = Y(q) phihat + c(q)`` in place of ``x``. The next measured sample then steps the
        learning term over the whole time since the last update, without a tracking term for
        that interval. Every argument is validated before any state changes, so an
        :class:`InvalidArgument` leaves the controller exactly as it was.

        In order (eqs. of the module docstring): regressor at ``q``; the sample's window
        ``(W_i, X_i)`` and absolute point offered to the stack; implicit step of update law (11)
        over the time since the last measured sample, with its regressor and error; projection;
        control law (6) with ``Jhat`` at the new estimate. Besides the Pinocchio calls of
        :meth:`KinematicRegressor.pinocchio_pass`, the step is one compiled call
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

        Returns:
            ``tau`` (n,) [rad/s], the command of law (6), to hold until the next call.

        Raises:
            InvalidArgument: Non-finite or non-increasing ``t``, non-finite ``q``, infinite ``x``,
                non-finite desired sample or rotation, or a wrong shape.
        """
        try:
            t = float(t)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InvalidArgument("t", f"time must be a number, got {t!r}") from None
        if not math.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        # shapes here (inline: this is the hot path), finiteness in the kernel; float64
        # arrays are taken as they are (np.asarray costs twice the test)
        if not (type(q) is _ndarray and q.dtype is _float64):
            q = np.asarray(q, dtype=float)
        q_full = q if q.shape == self._q_shape else self.configuration(q)
        shape = self._task_shape
        if x is None:
            x_measured = self._nan_x
        else:
            x_measured = x if type(x) is _ndarray and x.dtype is _float64 else np.asarray(x, float)
            if x_measured.shape != shape:
                self._task_vector(x, "x")
        if not (type(x_desired) is _ndarray and x_desired.dtype is _float64):
            x_desired = np.asarray(x_desired, dtype=float)
        if x_desired.shape != shape:
            self._task_vector(x_desired, "x_desired")
        if not (type(xd_dot) is _ndarray and xd_dot.dtype is _float64):
            xd_dot = np.asarray(xd_dot, dtype=float)
        if xd_dot.shape != shape:
            self._task_vector(xd_dot, "xd_dot")
        if self._has_orientation:
            if not (type(rotation) is _ndarray and rotation.dtype is _float64):
                rotation = None if rotation is None else np.asarray(rotation, dtype=float)
            if not (type(rotation_desired) is _ndarray and rotation_desired.dtype is _float64):
                rotation_desired = (
                    None if rotation_desired is None else np.asarray(rotation_desired, dtype=float)
                )
            if (
                rotation is None
                or rotation_desired is None
                or not (rotation.shape == _SHAPE_3x3 and rotation_desired.shape == _SHAPE_3x3)
            ):
                self._rotations(rotation, rotation_desired)  # raises, naming what is wrong
            R, R_d = cast(np.ndarray, rotation), cast(np.ndarray, rotation_desired)
        else:
            R = R_d = self._eye3
        pose, J6, Kr = self._pinocchio_pass(q_full)
        H = pose.homogeneous
        status = controller_step(
            self._f, self._i, self._windows.ring, t, q_full, J6, Kr, H, x_measured, x_desired,
            xd_dot, R, R_d,
        )  # fmt: skip
        if status > K.OK_MISSING:
            while status == K.NEED_GROW:  # more samples in a window than ring rows: grow, redo
                self._windows.grow()
                status = controller_step(
                    self._f, self._i, self._windows.ring, t, q_full, J6, Kr, H, x_measured,
                    x_desired, xd_dot, R, R_d,
                )  # fmt: skip
            if status > K.OK_MISSING:
                self._raise(status, t, q_full, x_measured, x_desired, xd_dot)
        self._pose = pose
        if self.recorder is not None:
            measured = None if status == K.OK_MISSING else x_measured
            self.recorder.append(t, self.task.active(q_full), measured)
        return self._tau.copy()

    def estimated_robot(self) -> Robot:
        """A copy of the nominal robot with the current estimate written into it."""
        return self.parameters.apply(self.robot, self.phi_hat)

    def lyapunov(self, e: np.ndarray, phi_true: np.ndarray) -> float:
        """``V = 1/2 e^T e + 1/2 phi_tilde^T Gamma^-1 phi_tilde``, eq. (16)."""
        phi_tilde = phi_true - self.phi_hat
        return float(0.5 * e @ e + 0.5 * phi_tilde @ (phi_tilde / self.adaptation_gain))

    # ------------------------------------------------------------- recording
    def record(self, path: str | Path, fsync: bool = False) -> LogWriter:
        """Append every sample given to :meth:`step` to a CSV log (see :mod:`adaptkin.io.logs`).

        Columns: ``t``, the active joints, the task axes; a missing measurement is written as
        empty cells. The file is flushed after every row, so a crash of the calling process
        loses at most the sample being written.

        Args:
            path: CSV file to create (overwritten).
            fsync: Also force every row to disk (survives power loss; slower).
        """
        self.stop_recording()
        self.recorder = LogWriter(path, self.task.joints, self.task.axes, fsync=fsync)
        return self.recorder

    def stop_recording(self) -> None:
        """Close the log opened by :meth:`record`, if any."""
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None

    # ----------------------------------------------------------------- state
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to resume exactly: estimate, stack, window buffer, last error and
        regressor, times, gate, and the settings and names (for checking compatibility).

        All values are numpy arrays (settings as a JSON string whose floats use ``repr``), so the
        dict can be written with ``np.savez`` and restored bit for bit.
        """
        stack = self.stack
        window = self._windows.samples
        m, p = self.task.dim, len(self.parameters)
        v = self._views
        pending = bool(v["iscal"][K.IS_PENDING])
        state = {
            "format": np.array("adaptkin.control.controller/1"),
            "settings": np.array(_settings_json(self.settings)),
            "param_names": np.array(self.parameters.names, dtype=str),
            "axes": np.array(self.task.axes, dtype=str),
            "joints": np.array(self.task.joints, dtype=str),
            "frame": np.array(self.task.frame),
            "phi_initial": np.array(self.phi_initial, dtype=float),
            "lower": self.lower.copy(),
            "upper": self.upper.copy(),
            "phi_hat": self.phi_hat.copy(),
            "stack_count": np.array(stack.count, dtype=np.int64),
            "window_t": np.array([s.t for s in window], dtype=float),
            "window_x_net": np.array([s.x_net for s in window], dtype=float).reshape(-1, m),
            "window_Y": np.array([s.Y for s in window], dtype=float).reshape(-1, m, p),
            "times": np.array(
                [
                    np.nan if self._last_t is None else self._last_t,
                    np.nan if self._last_update_t is None else self._last_update_t,
                    self._windows.last_record_t,
                ]
            ),
            "pending_t": np.array(v["scal"][K.SC_PEND_T] if pending else np.nan),
            "pending_x_net": v["pend_x"].copy() if pending else np.zeros(m),
            "pending_Y": v["pend_Y"].copy() if pending else np.zeros((m, p)),
            "last_error": v["last_e"].copy(),
            "last_W": v["last_W"].copy(),
            "last_measured_error": v["error"].copy(),
            "last_sigma_min": np.array(self.last_sigma_min),
            "last_clipped": np.array(self.last_clipped),
            "missing_count": np.array(self.missing_count, dtype=np.int64),
        }
        if isinstance(stack, InformationSum):
            state["stack_S"] = stack.S.copy()
            state["stack_b"] = stack.b.copy()
        else:
            state["stack_W"] = stack.W.copy()
            state["stack_X"] = stack.X.copy()
            state["stack_times"] = stack.times.copy()
        # not needed to resume, but to resume bit for bit: the stack's bound vector and
        # counters, and the cached operator of the update law
        for key in _KERNEL_STATE:
            state[f"kernel_{key}"] = v[key].copy()
        iscal = v["iscal"]
        state["kernel_counters"] = iscal[[K.IS_OFFERS]].copy()
        if self.gate is not None:
            for key, value in self.gate.state().items():
                state[f"gate_{key}"] = value
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict` taken from a controller with the same names and settings.

        Raises:
            InvalidArgument: The state belongs to another task, parameter set or settings.
        """
        own = self.state_dict()
        for key in ("format", "param_names", "axes", "joints", "frame", "settings"):
            if key not in state:
                raise InvalidArgument("state", f"lacks {key!r}; not a controller state")
            if not np.array_equal(np.asarray(state[key]), own[key]):
                raise InvalidArgument(
                    "state", f"{key} differs: saved {state[key]!s}, this controller {own[key]!s}"
                )
        optional = ("kernel_", "last_measured_error")  # absent from files of adaptkin <= 0.1
        missing = [k for k in own if k not in state and not k.startswith(optional)]
        if missing:
            raise InvalidArgument("state", f"lacks {missing}")
        for key in ("phi_initial", "lower", "upper", "phi_hat", "last_error", "last_W"):
            if np.shape(state[key]) != own[key].shape:
                raise InvalidArgument("state", f"{key} has shape {np.shape(state[key])}")
        self.phi_initial = np.array(state["phi_initial"], dtype=float)
        self.lower = np.array(state["lower"], dtype=float)
        self.upper = np.array(state["upper"], dtype=float)
        self.reset()
        v = self._views
        v["phi"][:] = np.asarray(state["phi_hat"], dtype=float)
        stack = self.stack
        if isinstance(stack, InformationSum):
            stack.restore(state["stack_S"], state["stack_b"], int(state["stack_count"]))
        else:
            stack.restore(
                state["stack_W"], state["stack_X"], state["stack_times"], int(state["stack_count"])
            )
        for key in _KERNEL_STATE:
            if f"kernel_{key}" in state and np.shape(state[f"kernel_{key}"]) == v[key].shape:
                v[key][...] = state[f"kernel_{key}"]
        if "kernel_counters" in state:
            v["iscal"][K.IS_OFFERS] = int(np.ravel(state["kernel_counters"])[0])
        samples = (
            Sample(float(t), np.array(xn), np.array(Y))
            for t, xn, Y in zip(
                state["window_t"], state["window_x_net"], state["window_Y"], strict=True
            )
        )
        last_t, last_update_t, last_record_t = (float(value) for value in state["times"])
        scal, iscal = v["scal"], v["iscal"]
        iscal[K.IS_HAS_T] = not np.isnan(last_t)
        scal[K.SC_LAST_T] = 0.0 if np.isnan(last_t) else last_t
        iscal[K.IS_HAS_UPDATE] = not np.isnan(last_update_t)
        scal[K.SC_LAST_UPDATE_T] = 0.0 if np.isnan(last_update_t) else last_update_t
        self._windows.restore(samples, last_record_t)
        pending_t = float(state["pending_t"]) if "pending_t" in state else np.nan
        iscal[K.IS_PENDING] = not np.isnan(pending_t)
        if not np.isnan(pending_t):
            scal[K.SC_PEND_T] = pending_t
            v["pend_x"][:] = state["pending_x_net"]
            v["pend_Y"][:] = state["pending_Y"]
        v["last_e"][:] = state["last_error"]
        v["last_W"][:] = state["last_W"]
        if "last_measured_error" in state:
            v["error"][:] = state["last_measured_error"]
        scal[K.SC_SIGMA] = float(state["last_sigma_min"])
        iscal[K.IS_SIGMA_KNOWN] = 1
        iscal[K.IS_CLIPPED] = bool(state["last_clipped"])
        iscal[K.IS_MISSING] = int(state["missing_count"])
        if self.gate is not None:
            self.gate.load({"residuals": state["gate_residuals"], "counts": state["gate_counts"]})

    def save(self, path: str | Path) -> Path:
        """Write :meth:`state_dict` to an ``.npz`` file (exact floats)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as handle:
            np.savez(handle, **self.state_dict())  # type: ignore[arg-type]
        return path

    @classmethod
    def load(
        cls, path: str | Path, robot: Robot, parameters: ParameterSet, task: Task
    ) -> AdaptiveController:
        """Rebuild a controller saved with :meth:`save` (settings are taken from the file).

        Args:
            path: The ``.npz`` written by :meth:`save`.
            robot, parameters, task: The same nominal robot, parameter selection and task.
        """
        with np.load(path, allow_pickle=False) as data:
            state = {key: data[key] for key in data.files}
        if "settings" not in state:
            raise InvalidArgument("path", f"{path} is not a saved controller state")
        settings = _settings_from_json(str(state["settings"]))
        controller = cls(robot, parameters, task, settings, np.array(state["phi_initial"]))
        controller.load_state_dict(state)
        return controller


def _settings_json(settings: ControllerSettings) -> str:
    """Settings as JSON (floats written with ``repr``, so they read back exactly)."""
    values = {}
    for f in fields(settings):
        value = getattr(settings, f.name)
        if f.name == "bounds" and value is not None:
            value = [np.asarray(v, dtype=float).tolist() for v in value]
        elif isinstance(value, np.ndarray | list | tuple):
            value = np.asarray(value, dtype=float).tolist()
        values[f.name] = value
    return json.dumps(values, sort_keys=True)


def _settings_from_json(text: str) -> ControllerSettings:
    values = json.loads(text)
    known = {f.name for f in fields(ControllerSettings)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidArgument("settings", f"unknown settings {unknown}; known: {sorted(known)}")
    if values.get("bounds") is not None:
        values["bounds"] = tuple(np.asarray(v) for v in values["bounds"])
    return ControllerSettings(**values)
