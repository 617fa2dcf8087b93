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

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .exceptions import InvalidArgument
from .history_stack import HistoryStack
from .parameters import ParameterSet
from .regressor import KinematicRegressor, Kinematics
from .robot import Robot
from .task import Task

#: Half-width [m] of the default bounds around the initial estimate.
DEFAULT_BOUND_HALF_WIDTH = 0.2


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and choices of the controller and update law.

    Defaults are the paper's gains (Sec. V) and adaptkin's choices for what the paper leaves open.

    Attributes:
        control_gain: ``K_e`` [1/s], scalar or one value per task axis. Paper: 1.5.
        adaptation_gain: ``Gamma`` [m^2/s... per unit], scalar or one per parameter. Paper: 0.5.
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

    def __post_init__(self) -> None:
        for name in ("learning_gain", "window", "record_interval", "singular_threshold"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.window <= 0:
            raise InvalidArgument("window", f"must be > 0 s, got {self.window}")
        if int(self.stack_size) < 1:
            raise InvalidArgument("stack_size", f"must be >= 1, got {self.stack_size}")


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
    sigma_min = float(np.linalg.svd(J, compute_uv=False)[-1])
    if sigma_min >= threshold:
        return np.linalg.solve(J, rhs), sigma_min
    damping2 = (1.0 - (sigma_min / threshold) ** 2) * max_damping**2
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping2 * np.eye(m), rhs), sigma_min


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


@dataclass
class _Sample:
    t: float
    x_net: np.ndarray  # x - c(q) on the task rows [m]
    Y: np.ndarray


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
        self.max_joint_velocity = (
            None
            if s.max_joint_velocity is None
            else _vector(s.max_joint_velocity, n, "max_joint_velocity")
        )
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to ``phi_initial``, empty stack."""
        m, p = self.task.dim, len(self.parameters)
        self.phi_hat = self._phi_initial.copy()
        self.stack = HistoryStack(self.settings.stack_size, p, m, self.settings.min_excitation)
        self._window: deque[_Sample] = deque()
        self._last_t: float | None = None
        self._last_record_t = -np.inf
        self._last_error = np.zeros(m)
        self._last_W = np.zeros((m, p))
        self.last_sigma_min = np.nan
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
        nq = self.robot.model.nq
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
        if not np.all(np.isfinite(full)):
            raise InvalidArgument("q", f"non-finite joint positions: {array}")
        return full

    def _task_vector(self, value: object, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape != (self.task.dim,):
            raise InvalidArgument(
                name,
                f"expected {self.task.dim} values ({','.join(self.task.axes)}), "
                f"got shape {array.shape}",
            )
        return array

    def _record_window(self, t: float, kin: Kinematics, x: np.ndarray) -> None:
        """Push a sample and offer the window ending at ``t`` to the stack (eqs. (12)-(13))."""
        window = self.settings.window
        self._window.append(_Sample(t, x - kin.c, kin.Y))
        # keep the newest sample at or before t - window as the oldest one
        while len(self._window) > 2 and self._window[1].t <= t - window + 1e-12:
            self._window.popleft()
        start = self._window[0]
        if start.t > t - window + 1e-12:
            return
        if t - self._last_record_t < self.settings.record_interval - 1e-12:
            return
        self._last_record_t = t
        end = self._window[-1]
        self.stack.consider(end.Y - start.Y, end.x_net - start.x_net, t)

    # -------------------------------------------------------------------- step
    def step(
        self,
        t: float,
        q: object,
        x: object,
        x_desired: object,
        xd_dot: object,
    ) -> np.ndarray:
        """Advance the estimator to time ``t`` and return the joint-velocity command.

        Args:
            t: Time [s], strictly increasing between calls.
            q: Measured joint positions: active joints (n,) or full configuration (nq,) [rad, m].
            x: Measured task-frame position (m,) [m] on the task axes.
            x_desired: Desired position (m,) [m].
            xd_dot: Desired velocity (m,) [m/s].

        Returns:
            ``tau`` (n,) [rad/s], the command of law (6), to hold until the next call.
        """
        t = float(t)
        if not np.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        if self._last_t is not None and t <= self._last_t:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        q_full = self.configuration(q)
        x = self._task_vector(x, "x")
        x_desired = self._task_vector(x_desired, "x_desired")
        xd_dot = self._task_vector(xd_dot, "xd_dot")
        kin = self.regressor.evaluate(q_full)
        self._record_window(t, kin, x)
        if self._last_t is not None:
            h = t - self._last_t
            phi = update_law_step(
                self.phi_hat,
                h,
                self.adaptation_gain,
                self._last_W,
                self._last_error,
                self.settings.learning_gain,
                self.stack.S,
                self.stack.b,
            )
            self.phi_hat = np.clip(phi, self.lower, self.upper)
        e = x_desired - x
        J_hat = kin.jacobian(self.phi_hat - self.parameters.nominal)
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
        self._last_error = e
        self._last_W = kin.W(tau)
        self._last_t = t
        self.kinematics = kin
        return tau

    def estimated_robot(self) -> Robot:
        """A copy of the nominal robot with the current estimate written into it."""
        return self.parameters.apply(self.robot, self.phi_hat)

    def lyapunov(self, e: np.ndarray, phi_true: np.ndarray) -> float:
        """``V = 1/2 e^T e + 1/2 phi_tilde^T Gamma^-1 phi_tilde``, eq. (16)."""
        phi_tilde = phi_true - self.phi_hat
        return float(0.5 * e @ e + 0.5 * phi_tilde @ (phi_tilde / self.adaptation_gain))
