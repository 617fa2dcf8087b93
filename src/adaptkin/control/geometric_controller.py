r"""Online calibration of the full geometric model: re-linearised integral concurrent learning.

Only translations enter the measured point linearly; origin rotations, joint offsets and the
base rotation do not. At a linearisation point ``theta_L`` the model is affine,

.. math::  x(q; \theta) = x(q; \theta_L) + Y(q; \theta_L)(\theta - \theta_L) + O(|\theta -
    \theta_L|^2),

which is the translation-only structure ``x = Y theta + c`` with ``c = x(q; theta_L) - Y
theta_L``. So the one estimator (:class:`adaptkin.estimation.estimator.Estimator`) runs
unchanged on ``x_net = x - c`` and ``Y``: window integrals (12)-(13), absolute points, the
information sum ``S = sum Y_i^T Y_i``, ``b = sum Y_i^T x_net_i``, update law (11) stepped
implicitly, the projection. Its learning term ``k_cl Gamma (b - S theta)`` is then the
Gauss-Newton direction of the calibration cost linearised at ``theta_L``; at the truth the
linearisation is the paper's system exactly, so what remains of its convergence argument is
local: exponential convergence near the true geometry, once ``S`` has full rank in the
identifiable directions.

**Re-linearisation** (:class:`RelinearizationSettings`): when ``max |theta - theta_L|`` passes
``threshold`` (at most once per ``min_interval``), the model is rebuilt at ``theta_L = theta``
(new samples are linearised there) and the window ring is emptied (its samples belong to the
old linearisation). The information holds each point's first-order model at the linearisation
it arrived under; while those models agree with the new linearisation to within ``refresh``
[m] (checked on a few reservoir points), the information is kept, so that it goes on summing
every sample, as the batch fit does. Otherwise (the transient, when the estimate moves far)
``S`` and ``b`` are rebuilt from a reservoir of kept absolute points ``(q_i, x_i, R_i)`` (one
per ``record_interval``, at most ``reservoir``; halved by dropping every other one when full),
with ``Y`` and ``x_net`` at the new ``theta_L``: one Gauss-Newton step on the reservoir, the
learning term converging between them.

**Control law (6)** uses the Jacobian of the measured point of the model at ``theta_L``
(:class:`adaptkin.model.geometric_model.Linearization`, which includes the base and the
marker), damped near singularities. The tracking term ``-Gamma W^T e`` of update law (11) is
left out (``W = 0``): for nonlinear parameters its ``W`` is the derivative of the Jacobian with
respect to ``theta``; the learning term alone identifies, and the tracking error converges
through ``K_e`` as ``Jhat`` does.

Orientation rows of a pose task carry information here (rotations are parameters): the
residual ``log3(R_measured R(q; theta_L)^T)`` [rad], weighted by ``w_R`` [m/rad], is ``x - c``
on those rows, in the measurement frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from adaptkin.checks import as_vector
from adaptkin.control.law import damped_solve
from adaptkin.control.settings import ControllerSettings
from adaptkin.estimation.estimator import Estimator
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel, Linearization
from adaptkin.model.task import Task

__all__ = ["GeometricController", "RelinearizationSettings"]


@dataclass(frozen=True)
class RelinearizationSettings:
    """When and on what the full model is re-linearised (module docstring).

    Attributes:
        threshold: Re-linearise when an estimate moved this far from ``theta_L`` [m or rad].
        refresh, refresh_ratio: Rebuild the information from the reservoir when the first-order
            models of the points it holds are off, at the new ``theta_L``, by more than
            ``max(refresh, refresh_ratio * residual RMS)`` [m] (measured on ``probes``
            reservoir points against each linearisation the information holds; the residual
            RMS is that of the same points, the noise once converged); otherwise keep it.
        probes: Reservoir points on which that error is measured.
        min_interval: Least time between two re-linearisations [s].
        reservoir: Most absolute points kept for re-linearisation.
        record_interval: Least time between two kept points [s].
    """

    threshold: float = 1e-7
    refresh: float = 1e-9
    refresh_ratio: float = 0.01
    probes: int = 16
    min_interval: float = 0.1
    reservoir: int = 1000
    record_interval: float = 0.01

    def __post_init__(self) -> None:
        for name in ("threshold", "refresh", "refresh_ratio", "min_interval", "record_interval"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.probes < 1:
            raise InvalidArgument("probes", f"must be >= 1, got {self.probes}")
        if self.reservoir < 2:
            raise InvalidArgument("reservoir", f"must be >= 2, got {self.reservoir}")


class GeometricController:
    """Streaming controller and estimator of the full geometric model (module docstring).

    Args:
        geometry: The model with its selected parameters.
        task: Square task on ``geometry.robot`` (axes in the measurement frame).
        settings: Gains and the estimator's choices (the information is always the sum, with
            absolute points: re-linearisation needs the points).
        relinearization: When to re-linearise.
        theta_initial: Initial estimate (p,); default zero (the nominal model).
        orientation_weight: ``w_R`` [m/rad] of the orientation rows in the information (as
            :class:`adaptkin.calibration.geometric_fit.FitSettings`): the tracker's position
            noise over its orientation noise.
    """

    def __init__(
        self,
        geometry: GeometricModel,
        task: Task,
        settings: ControllerSettings | None = None,
        relinearization: RelinearizationSettings | None = None,
        theta_initial: Sequence[float] | np.ndarray | None = None,
        orientation_weight: float = 0.1,
    ) -> None:
        if not (np.isfinite(orientation_weight) and orientation_weight > 0):
            raise InvalidArgument("orientation_weight", "must be finite and > 0 [m/rad]")
        self.orientation_weight = float(orientation_weight)
        if task.dim != task.n_joints:
            raise InvalidArgument("task", f"control law (6) needs a square task, got {task.dim}")
        if task.frame != geometry.frame:
            raise InvalidArgument(
                "task", f"frame {task.frame!r} is not the model's {geometry.frame!r}"
            )
        self.geometry, self.task = geometry, task
        base = settings or ControllerSettings()
        self.settings = replace(base, information="sum", absolute_points=True)
        self.relinearization = relinearization or RelinearizationSettings()
        initial = np.zeros(geometry.size) if theta_initial is None else theta_initial
        self._initial = geometry.check(initial, "theta_initial").copy()
        self._rows = list(task.rows)
        self._position = [k for k, r in enumerate(self._rows) if r < 3]
        self._orientation = [k for k, r in enumerate(self._rows) if r >= 3]
        self._v = list(task.v_indices)
        self.control_gain = as_vector(self.settings.control_gain, task.dim, "control_gain")
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to the initial one, model linearised there."""
        self.estimator = Estimator(self.settings.estimator(), self._initial, self.task.dim)
        self.linearization: Linearization = self.geometry.linearize(self._initial)
        self._reservoir: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._stride = 1
        self._seen = 0
        self._last_kept = -np.inf
        self._last_relinearized = -np.inf
        # linearisations the information's points were taken under
        self._held: list[Linearization] = [self.linearization]
        self.relinearizations = 0
        self.refreshes = 0
        self.last_error = np.zeros(self.task.dim)
        self.last_sigma_min = float("nan")
        self._last_t: float | None = None

    @property
    def phi_hat(self) -> np.ndarray:
        """The estimate ``theta`` (p,) (a copy)."""
        return self.estimator.phi_hat

    @property
    def phi_initial(self) -> np.ndarray:
        """The initial estimate (p,) (a copy)."""
        return self._initial.copy()

    @property
    def stack(self):  # type: ignore[no-untyped-def]
        """The estimator's information sum."""
        return self.estimator.information

    def _net(self, q_full: np.ndarray, x: np.ndarray, R: np.ndarray | None, lin: Linearization):
        """``(Y, x_net, measurement)`` of a measured sample at ``lin`` on the task rows."""
        m = lin.evaluate(q_full)
        Y = m.Y[self._rows]
        r = np.empty(self.task.dim)
        for k in self._position:
            r[k] = x[self._rows[k]] - m.x[self._rows[k]]
        if self._orientation:
            assert R is not None
            rot = pin.log3(R @ m.R.T)
            w = self.orientation_weight
            for k in self._orientation:
                r[k] = w * rot[self._rows[k] - 3]
                Y[k] *= w
        return Y, r + Y @ lin.theta, m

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
        """One control period (module docstring); returns ``tau`` (n,) [rad/s].

        Args:
            t: Time [s], increasing.
            q: Active (n,) or full (nq,) joint positions.
            x: Measured point (3,) [m] in the measurement frame (all three components, whatever
                the task axes), or None when missing.
            x_desired: Desired task vector (m,) (position rows [m]; orientation rows ignored).
            xd_dot: Desired velocity (m,) [m/s, rad/s].
            rotation, rotation_desired: Measured and desired orientation (3, 3) for pose tasks.
        """
        t = float(t)
        if self._last_t is not None and not t > self._last_t:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        q_arr = np.asarray(q, dtype=float)
        q_full = (
            q_arr
            if q_arr.shape == (self.geometry.robot.model.nq,)
            else self.task.configuration(q_arr)
        )
        xd, xd_dot = np.asarray(x_desired, dtype=float), np.asarray(xd_dot, dtype=float)
        R = None if rotation is None else np.asarray(rotation, dtype=float)
        R_d = None if rotation_desired is None else np.asarray(rotation_desired, dtype=float)
        if self._orientation and (R is None or R_d is None):
            raise InvalidArgument(
                "rotation", "a pose task needs the measured and desired rotations"
            )
        lin = self.linearization
        measured = x is not None and bool(np.all(np.isfinite(np.asarray(x, dtype=float))))
        if measured:
            x_m = np.asarray(x, dtype=float)
            Y, x_net, m = self._net(q_full, x_m, R, lin)
            self.estimator.observe(t, Y, x_net)
            self._keep(t, q_full, x_m, R)
        else:
            m = lin.evaluate(q_full)
            x_m = m.x + m.Y[:3] @ (self.estimator.arrays.phi - lin.theta)
        e = np.empty(self.task.dim)
        for k in self._position:
            e[k] = xd[k] - x_m[self._rows[k]]
        if self._orientation:
            assert R_d is not None
            rot = pin.log3(R_d @ (R if R is not None else m.R).T)
            for k in self._orientation:
                e[k] = rot[self._rows[k] - 3]
        J = m.J[self._rows][:, self._v]
        s = self.settings
        tau, self.last_sigma_min = damped_solve(
            J, xd_dot + self.control_gain * e, s.singular_threshold, s.max_damping
        )
        self.last_error = e
        self._last_t = t
        self._maybe_relinearize(t)
        return tau

    def _keep(self, t: float, q: np.ndarray, x: np.ndarray, R: np.ndarray | None) -> None:
        """Add a reservoir point every ``record_interval`` (every ``stride``-th when thinned)."""
        relin = self.relinearization
        if t - self._last_kept < relin.record_interval - 1e-12:
            return
        self._last_kept = t
        self._seen += 1
        if self._seen % self._stride:
            return
        self._reservoir.append((q.copy(), x.copy(), np.eye(3) if R is None else R.copy()))
        if len(self._reservoir) >= relin.reservoir:
            self._reservoir = self._reservoir[::2]
            self._stride *= 2

    def _maybe_relinearize(self, t: float) -> None:
        relin = self.relinearization
        if t - self._last_relinearized < relin.min_interval or not self._reservoir:
            return
        theta = self.estimator.arrays.phi
        if np.max(np.abs(theta - self.linearization.theta)) <= relin.threshold:
            return
        self.relinearize()
        self._last_relinearized = t

    def _model_error(self, lin: Linearization) -> tuple[float, float]:
        """``(largest error, residual RMS)`` [m, weighted rad] of the first-order models the
        information holds, at ``lin.theta``: ``|f(q; theta) - f(q; theta_h) - Y(q; theta_h)
        (theta - theta_h)|`` on probe points of the reservoir, for each held linearisation
        ``theta_h``; and the RMS of those points' residuals at ``theta``."""
        probes = self._reservoir[:: max(1, len(self._reservoir) // self.relinearization.probes)]
        worst, squares = 0.0, []
        for q, x, R in probes:
            Y, x_net, _ = self._net(q, x, R, lin)
            exact = x_net - Y @ lin.theta  # residual at theta
            squares.append(float(exact @ exact) / exact.size)
            for held in self._held:
                Yh, x_net_h, _ = self._net(q, x, R, held)
                linear = x_net_h - Yh @ lin.theta  # the held first-order model's residual
                worst = max(worst, float(np.max(np.abs(exact - linear))))
        return worst, float(np.sqrt(np.mean(squares))) if squares else 0.0

    def relinearize(self) -> None:
        """Rebuild the model at the current estimate; rebuild the information from the
        reservoir if it holds points linearised farther than ``refresh`` from it, else keep
        it (and empty the window ring, whose samples belong to the old linearisation)."""
        theta = self.estimator.phi_hat
        lin = self.geometry.linearize(theta)
        error, residual = self._model_error(lin)
        relin = self.relinearization
        if error > max(relin.refresh, relin.refresh_ratio * residual):
            p = self.geometry.size
            S, b = np.zeros((p, p)), np.zeros(p)
            for q, x, R in self._reservoir:
                Y, x_net, _ = self._net(q, x, R, lin)
                S += Y.T @ Y
                b += Y.T @ x_net
            self.estimator.restart_information(S, b, len(self._reservoir))
            self._held = []
            self.refreshes += 1
        else:
            a = self.estimator.arrays
            self.estimator.restart_information(a.S.copy(), a.b.copy(), int(a.stack_counts[0]))
        self._held.append(lin)
        self.linearization = lin
        self.relinearizations += 1
