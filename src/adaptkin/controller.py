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

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv, dgesvd

from .exceptions import InvalidArgument
from .history_stack import HistoryStack, InformationSum
from .logs import LogWriter
from .parameters import ParameterSet
from .regressor import KinematicRegressor, Kinematics
from .robot import Robot
from .robust import GateSettings, ResidualGate
from .task import Task
from .windows import Sample, WindowBuffer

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
            differences cannot (:mod:`adaptkin.identifiability`). Not in the paper; off by default
            (the paper preset), on for arms (:func:`adaptkin.arms.arm_experiment`).
        max_window_ratio: A window whose actual length exceeds ``max_window_ratio * window``
            (after a gap in the samples or missing measurements) is not recorded.
        outlier_ratio: If set, windows are screened by :class:`adaptkin.robust.ResidualGate`
            with this ratio before being offered to the stack (robust rule); None: off.
        information: ``"stack"``: the paper's history stack of ``stack_size`` points
            (:class:`adaptkin.history_stack.HistoryStack`); ``"sum"``: every offered point is
            summed and none forgotten (:class:`adaptkin.history_stack.InformationSum`), so the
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


def damped_solve(
    J: np.ndarray, rhs: np.ndarray, threshold: float, max_damping: float
) -> tuple[np.ndarray, float]:
    """Solve ``J tau = rhs``, damped near singularities.

    Exact inverse while ``sigma_min(J) >= threshold``; below it, damped least squares
    ``tau = J^T (J J^T + lambda^2 I)^-1 rhs`` with
    ``lambda^2 = (1 - (sigma_min / threshold)^2) max_damping^2`` (Nakamura & Hanafusa).

    Returns:
        ``(tau, sigma_min)``.
    """
    # LAPACK directly (dgesvd, dgesv): the same factorisations as numpy's, without its overhead
    _, singular_values, _, info = dgesvd(J, compute_uv=0)
    sigma_min = (
        float(singular_values[-1])
        if info == 0
        else float(np.linalg.svd(J, compute_uv=False)[-1])  # pragma: no cover
    )
    if sigma_min >= threshold:
        _, _, tau, info = dgesv(J, rhs)
        return (tau if info == 0 else np.linalg.solve(J, rhs)), sigma_min
    damping2 = (1.0 - (sigma_min / threshold) ** 2) * max_damping**2
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping2 * np.eye(m), rhs), sigma_min


def orientation_error(rotation: np.ndarray, rotation_desired: np.ndarray) -> np.ndarray:
    r"""Minimal orientation error in the world frame, (3,) [rad].

    .. math::  e_R = \log_3(R_d R^T)

    the rotation vector that carries the measured orientation ``R`` (frame to world) onto the
    desired ``R_d``, expressed in world axes. For small errors
    ``d/dt e_R = omega_d - omega`` with ``omega`` the world angular velocity, i.e. the angular
    rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian, so law (6) applies row by row.
    """
    return pin.log3(np.asarray(rotation_desired) @ np.asarray(rotation).T)


def update_law_step(
    phi_hat: np.ndarray,
    h: float,
    gamma: np.ndarray,
    W: np.ndarray,
    e: np.ndarray,
    learning_gain: float,
    S: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """One implicit step of update law (11) over ``h`` [s] (before projection).

    ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``.
    """
    p = phi_hat.size
    lhs = np.eye(p) + (h * learning_gain) * (gamma[:, None] * S)
    rhs = phi_hat + h * (-(gamma * (W.T @ e)) + learning_gain * gamma * b)
    return np.linalg.solve(lhs, rhs)


_sum = np.add.reduce


def _all_finite(array: np.ndarray) -> bool:
    """``np.isfinite(array).all()`` for a 1-D array, with a cheaper first test: the sum is
    finite (NaN or inf entries make it NaN or inf; only overflow near 1.8e308 needs the full
    test)."""
    return math.isfinite(_sum(array)) or bool(np.isfinite(array).all())


class ImplicitUpdate:
    r"""Update law (11) stepped implicitly, as :func:`update_law_step`, with its operator cached.

    .. math::  \hat\phi^+ = A \hat\phi + c - G\, W^T e, \qquad
        A = (I + h k_{cl} \Gamma S)^{-1},\; c = h k_{cl} A \Gamma b,\; G = h A \Gamma .

    The stack's ``S`` and ``b`` are new arrays after every change. A step whose ``S``, ``b`` and
    ``h`` (within 1e-9 relative: sample times such as ``k * dt`` jitter in their last bits) are
    those of the previous step uses the cached operator, three small products; otherwise the
    step solves the system directly (LAPACK ``dgesv``), and the operator is built on the second
    step with unchanged inputs. So a history stack (``S`` constant for many steps) pays one
    factorisation per change, and an information sum (``S`` new every sample) one solve per step.

    Args:
        gamma: Adaptation gains (p,).
        learning_gain: ``k_cl``.
    """

    def __init__(self, gamma: np.ndarray, learning_gain: float) -> None:
        self.gamma = np.asarray(gamma, dtype=float)
        self.learning_gain = float(learning_gain)
        self._key: tuple[object, object, float] | None = None
        self._built = False
        p = self.gamma.size
        self._eye = np.eye(p)
        self._A, self._c, self._G = np.eye(p), np.zeros(p), np.zeros((p, p))

    def step(
        self,
        phi_hat: np.ndarray,
        h: float,
        W: np.ndarray,
        e: np.ndarray,
        S: np.ndarray,
        b: np.ndarray,
    ) -> np.ndarray:
        """``phihat+`` (before projection) for the step ``h`` [s] from ``phi_hat``."""
        key = self._key
        same = key is not None and key[0] is S and key[1] is b and abs(key[2] - h) <= 1e-9 * h
        if same and self._built:
            return self._A @ phi_hat + self._c - self._G @ (W.T @ e)
        gamma, k_cl = self.gamma, self.learning_gain
        lhs = self._eye + (h * k_cl) * (gamma[:, None] * S)
        if not same:  # inputs changed: solve this step directly, build if they stay
            self._key, self._built = (S, b, h), False
            rhs = phi_hat + h * (k_cl * (gamma * b) - gamma * (W.T @ e))
            _, _, phi, info = dgesv(lhs, rhs)
            return phi if info == 0 else np.linalg.solve(lhs, rhs)
        _, _, A, info = dgesv(lhs, self._eye)
        if info != 0:  # pragma: no cover - singular only for a non-positive S
            A = np.linalg.solve(lhs, self._eye)
        self._A = A
        self._c = A @ ((h * k_cl) * (gamma * b))
        self._G = A * (h * gamma)
        self._built = True
        return self._A @ phi_hat + self._c - self._G @ (W.T @ e)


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
        self._task_shape = (m,)
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to ``phi_initial``, empty stack."""
        m, p = self.task.dim, len(self.parameters)
        self.phi_hat = self._phi_initial.copy()
        self._update = ImplicitUpdate(self.adaptation_gain, self.settings.learning_gain)
        self.stack: HistoryStack | InformationSum = (
            InformationSum(p, m, self.settings.min_excitation)
            if self.settings.information == "sum"
            else HistoryStack(self.settings.stack_size, p, m, self.settings.min_excitation)
        )
        s = self.settings
        self._windows = WindowBuffer(s.window, s.record_interval, s.max_window_ratio)
        self._last_t: float | None = None
        self._last_update_t: float | None = None
        self._pending_absolute: Sample | None = None
        self.gate = (
            None
            if self.settings.outlier_ratio is None
            else ResidualGate(GateSettings(ratio=self.settings.outlier_ratio))
        )
        self.missing_count = 0
        if not hasattr(self, "recorder"):
            self.recorder: LogWriter | None = None
        self._last_error = np.zeros(m)
        self._last_W = np.zeros((m, p))
        self.last_sigma_min = np.nan
        self.last_error = np.zeros(m)
        self.last_clipped = False
        self.kinematics: Kinematics | None = None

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
        if not _all_finite(full):
            raise InvalidArgument("q", f"non-finite joint positions: {array}")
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

    def _record_window(self, t: float, kin: Kinematics, x: np.ndarray) -> None:
        """Push a sample and offer the window ending at ``t`` to the stack (eqs. (12)-(13))."""
        due = self._windows.push(t, x - kin.c, kin.Y)
        self._offer_pending_absolute()  # before this sample's window, if any
        if due is None:
            return
        start, end = due
        W, X = end.Y - start.Y, end.x_net - start.x_net
        if self.gate is not None and not self.gate.accept(
            float(np.linalg.norm(X - W @ self.phi_hat))
        ):
            return
        self.stack.consider(W, X, t)
        if self.settings.absolute_points:
            # the window's end sample, offered at the next sample so that no step pays two
            # stack offers (the control step's p99); it passed the window's outlier gate
            self._pending_absolute = end

    def _offer_pending_absolute(self) -> None:
        """Offer the absolute-position point kept from the last recorded window, if any."""
        if self._pending_absolute is not None:
            point, self._pending_absolute = self._pending_absolute, None
            self.stack.consider(point.Y, point.x_net, point.t)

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
                non-finite desired sample, or a wrong shape.
        """
        try:
            t = float(t)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InvalidArgument("t", f"time must be a number, got {t!r}") from None
        if not math.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        if self._last_t is not None and t <= self._last_t:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        q_full = self.configuration(q)
        x_measured = None if x is None else self._task_vector(x, "x")
        if x_measured is not None and not math.isfinite(_sum(x_measured)):
            if np.any(np.isinf(x_measured)):
                raise InvalidArgument(
                    "x", f"infinite measurement (use NaN for missing): {x_measured}"
                )
            if not np.all(np.isfinite(x_measured)):
                x_measured = None
        x_desired = self._task_vector(x_desired, "x_desired")
        xd_dot = self._task_vector(xd_dot, "xd_dot")
        if not math.isfinite(_sum(x_desired) + _sum(xd_dot)):  # one test for both, then which
            for name, value in (("x_desired", x_desired), ("xd_dot", xd_dot)):
                if not _all_finite(value):
                    raise InvalidArgument(name, f"non-finite entries: {value}")
        orientation = self._orientation_rows
        e_rotation = None
        if orientation.size:
            e_rotation = self._rotation_error(rotation, rotation_desired)
        # ---- everything is valid: from here on the state changes
        kin = self.regressor.evaluate(q_full)
        if self.recorder is not None:
            self.recorder.append(t, self.task.active(q_full), x_measured)
        if x_measured is None:
            return self._step_missing(t, kin, x_desired, xd_dot, e_rotation)
        x = x_measured
        if orientation.size:
            x = x.copy()
            x[orientation] = 0.0  # Y and c are zero there: no information on phi
        self._record_window(t, kin, x)
        if self._last_update_t is not None:
            h = t - self._last_update_t
            phi = self._update.step(
                self.phi_hat, h, self._last_W, self._last_error, self.stack.S, self.stack.b
            )
            self.phi_hat = np.minimum(np.maximum(phi, self.lower), self.upper)  # projection
        e = x_desired - x
        if e_rotation is not None:
            e[orientation] = e_rotation
        tau = self._command(kin, e, xd_dot)
        self._last_error = e
        self.last_error = e
        self._last_W = kin.W(tau)
        self._last_t = t
        self._last_update_t = t
        self.kinematics = kin
        return tau

    def _rotation_error(self, rotation: object, rotation_desired: object) -> np.ndarray:
        """Orientation error on the task's orientation axes, validated (no state change)."""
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
        if not (np.isfinite(R).all() and np.isfinite(R_d).all()):
            raise InvalidArgument("rotation", "non-finite rotation matrix")
        return orientation_error(R, R_d)[self._orientation_axes]

    def _command(self, kin: Kinematics, e: np.ndarray, xd_dot: np.ndarray) -> np.ndarray:
        J_hat = kin.jacobian(self.phi_hat - self._phi0)
        tau, self.last_sigma_min = damped_solve(
            J_hat,
            xd_dot + self.control_gain * e,
            self.settings.singular_threshold,
            self.settings.max_damping,
        )
        self.last_clipped = False
        if self.max_joint_velocity is not None:
            clipped = np.clip(tau, -self.max_joint_velocity, self.max_joint_velocity)
            self.last_clipped = bool(np.any(clipped != tau))
            tau = clipped
        return tau

    def _step_missing(
        self,
        t: float,
        kin: Kinematics,
        x_desired: np.ndarray,
        xd_dot: np.ndarray,
        e_rotation: np.ndarray | None,
    ) -> np.ndarray:
        """Command from the predicted position; no window, no update (see :meth:`step`)."""
        x_hat = kin.Y @ self.phi_hat + kin.c
        e = x_desired - x_hat
        if e_rotation is not None:
            e[self._orientation_rows] = e_rotation
        tau = self._command(kin, e, xd_dot)
        m, p = self.task.dim, len(self.parameters)
        self._last_error = np.zeros(m)
        self._last_W = np.zeros((m, p))
        self._last_t = t
        self.missing_count += 1
        self.kinematics = kin
        return tau

    def estimated_robot(self) -> Robot:
        """A copy of the nominal robot with the current estimate written into it."""
        return self.parameters.apply(self.robot, self.phi_hat)

    def lyapunov(self, e: np.ndarray, phi_true: np.ndarray) -> float:
        """``V = 1/2 e^T e + 1/2 phi_tilde^T Gamma^-1 phi_tilde``, eq. (16)."""
        phi_tilde = phi_true - self.phi_hat
        return float(0.5 * e @ e + 0.5 * phi_tilde @ (phi_tilde / self.adaptation_gain))

    # ------------------------------------------------------------- recording
    def record(self, path: str | Path, fsync: bool = False) -> LogWriter:
        """Append every sample given to :meth:`step` to a CSV log (see :mod:`adaptkin.logs`).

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
        window = list(self._windows.samples)
        m, p = self.task.dim, len(self.parameters)
        state = {
            "format": np.array("adaptkin.controller/1"),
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
            "pending_t": np.array(
                np.nan if self._pending_absolute is None else self._pending_absolute.t
            ),
            "pending_x_net": (
                np.zeros(m) if self._pending_absolute is None else self._pending_absolute.x_net
            ).copy(),
            "pending_Y": (
                np.zeros((m, p)) if self._pending_absolute is None else self._pending_absolute.Y
            ).copy(),
            "last_error": self._last_error.copy(),
            "last_W": self._last_W.copy(),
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
        missing = [k for k in own if k not in state]
        if missing:
            raise InvalidArgument("state", f"lacks {missing}")
        for key in ("phi_initial", "lower", "upper", "phi_hat", "last_error", "last_W"):
            if np.shape(state[key]) != own[key].shape:
                raise InvalidArgument("state", f"{key} has shape {np.shape(state[key])}")
        self.phi_initial = np.array(state["phi_initial"], dtype=float)
        self.lower = np.array(state["lower"], dtype=float)
        self.upper = np.array(state["upper"], dtype=float)
        self.reset()
        self.phi_hat = np.array(state["phi_hat"], dtype=float)
        stack = self.stack
        if isinstance(stack, InformationSum):
            stack.restore(state["stack_S"], state["stack_b"], int(state["stack_count"]))
        else:
            stack.W[:] = state["stack_W"]
            stack.X[:] = state["stack_X"]
            stack.times[:] = state["stack_times"]
            stack.count = int(state["stack_count"])
            for slot in range(stack.count):
                stack._store(slot, stack.W[slot].copy(), stack.X[slot].copy(), stack.times[slot])
            if stack.count:
                stack._refresh()
        samples = (
            Sample(float(t), np.array(xn), np.array(Y))
            for t, xn, Y in zip(
                state["window_t"], state["window_x_net"], state["window_Y"], strict=True
            )
        )
        last_t, last_update_t, last_record_t = (float(v) for v in state["times"])
        self._last_t = None if np.isnan(last_t) else last_t
        self._last_update_t = None if np.isnan(last_update_t) else last_update_t
        self._windows.restore(samples, last_record_t)
        pending_t = float(state["pending_t"]) if "pending_t" in state else np.nan
        self._pending_absolute = (
            None
            if np.isnan(pending_t)
            else Sample(
                pending_t,
                np.array(state["pending_x_net"], dtype=float),
                np.array(state["pending_Y"], dtype=float),
            )
        )
        self._last_error = np.array(state["last_error"], dtype=float)
        self._last_W = np.array(state["last_W"], dtype=float)
        self.last_sigma_min = float(state["last_sigma_min"])
        self.last_clipped = bool(state["last_clipped"])
        self.missing_count = int(state["missing_count"])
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
