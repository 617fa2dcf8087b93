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
``S`` and ``b`` are rebuilt from a reservoir of kept absolute points ``(q_i, x_i, R_i)`` (every
measured sample by default, at most ``reservoir``; halved by dropping every other one when full)
with ``Y`` and ``x_net`` at the new ``theta_L``: one Gauss-Newton step on the reservoir, the
learning term converging between them. The rebuild is spread over the next control steps
(``chunk`` points each), so that no step pays for it whole; the estimate follows the old
information until the new one is complete, then both the model and the information switch.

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

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from adaptkin._kernels.geometric_state import GeometricArrays, geometric_struct
from adaptkin._kernels.geometric_step import (
    INPUTS_BAD,
    INPUTS_OK,
    NEED_GROW,
    accumulate_points,
    geometric_inputs,
    geometric_step,
)
from adaptkin.checks import as_vector
from adaptkin.control.inputs import as_floats, check_rotations
from adaptkin.control.relinearization import RelinearizationSettings
from adaptkin.control.settings import ControllerSettings
from adaptkin.estimation.estimator import Estimator
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel, Linearization
from adaptkin.model.task import Task

__all__ = ["GeometricController", "RelinearizationSettings"]  # (the settings re-exported)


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
        update_interval: Least time between two steps of update law (11) [s]
            (:class:`adaptkin.estimation.estimator.EstimatorSettings`): every sample still
            enters the information; the ``p x p`` implicit solve is made every 5 ms.
    """

    def __init__(
        self,
        geometry: GeometricModel,
        task: Task,
        settings: ControllerSettings | None = None,
        relinearization: RelinearizationSettings | None = None,
        theta_initial: Sequence[float] | np.ndarray | None = None,
        orientation_weight: float = 0.1,
        update_interval: float = 0.005,
    ) -> None:
        if not (np.isfinite(update_interval) and update_interval >= 0):
            raise InvalidArgument("update_interval", f"must be >= 0 s, got {update_interval}")
        self.update_interval = float(update_interval)
        if not (np.isfinite(orientation_weight) and orientation_weight > 0):
            raise InvalidArgument("orientation_weight", "must be finite and > 0 [m/rad]")
        if task.dim != task.n_joints:
            raise InvalidArgument("task", f"control law (6) needs a square task, got {task.dim}")
        if task.frame != geometry.frame:
            raise InvalidArgument(
                "task", f"frame {task.frame!r} is not the model's {geometry.frame!r}"
            )
        self.geometry, self.task = geometry, task
        self.orientation_weight = float(orientation_weight)
        base = settings or ControllerSettings()
        self.settings = replace(base, information="sum", absolute_points=True)
        self.relinearization = relinearization or RelinearizationSettings()
        initial = np.zeros(geometry.size) if theta_initial is None else theta_initial
        self._initial = geometry.check(initial, "theta_initial").copy()
        self._orientation = any(r >= 3 for r in task.rows)
        self.control_gain = as_vector(self.settings.control_gain, task.dim, "control_gain")
        limit = self.settings.max_joint_velocity
        self._velocity_limit = (
            None if limit is None else as_vector(limit, task.n_joints, "max_joint_velocity")
        )
        self._nq = geometry.robot.model.nq
        self._eye3 = np.eye(3)
        self.reset()

    def reset(self) -> None:
        """Forget all data: estimate back to the initial one, model linearised there."""
        estimator = replace(self.settings.estimator(), update_interval=self.update_interval)
        self.estimator = Estimator(estimator, self._initial, self.task.dim)
        p, nv = self.geometry.size, self.geometry.robot.model.nv
        self.arrays = GeometricArrays.allocate(
            self.estimator.arrays, np.array(self.task.rows), np.array(self.task.v_indices), p, nv
        )
        config = self.arrays.config[0]
        config["singular_threshold"] = self.settings.singular_threshold
        config["max_damping"] = self.settings.max_damping
        config["orientation_weight"] = self.orientation_weight
        self.arrays.control_gain[:] = self.control_gain
        self._install(self.arrays, self.geometry.linearize(self._initial))
        self.linearization: Linearization
        capacity = self.relinearization.reservoir
        # np.full writes every page now (np.zeros would map them at the steps' first writes,
        # a page fault every few dozen steps)
        self._q = np.full((capacity, self._nq), 0.0)
        self._x = np.full((capacity, 3), 0.0)
        self._R = np.full((capacity, 3, 3), 0.0)
        self._count = 0
        self._stride = 1
        self._seen = 0
        self._last_kept = -np.inf
        self._last_checked = -np.inf
        self._held: list[Linearization] = [self.linearization]
        self._pending: tuple[Linearization, GeometricArrays, np.ndarray, np.ndarray] | None = None
        self._pending_next = 0
        self.relinearizations = 0
        self.refreshes = 0
        self._last_t: float | None = None

    def _install(self, arrays: GeometricArrays, lin: Linearization) -> None:
        """Make ``lin`` the linearisation of ``arrays`` (and of the step, for the main arrays)."""
        maps = lin.maps
        for name in maps._fields:
            setattr(arrays, name, np.array(getattr(maps, name)))
        arrays.lin_theta = lin.theta.copy()
        if arrays is self.arrays:
            self.linearization = lin
            self._struct = geometric_struct(arrays)

    # ------------------------------------------------------------------ reading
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

    @property
    def last_error(self) -> np.ndarray:
        """Tracking error (m,) of the last step [m, rad] (a copy)."""
        return self.arrays.error.copy()

    @property
    def last_sigma_min(self) -> float:
        """``sigma_min`` of the last step's task Jacobian (NaN when certified above the damping
        threshold without being computed)."""
        return float(self.arrays.clock[0]["sigma_min"])

    @property
    def reservoir_size(self) -> int:
        """Points kept for re-linearisation."""
        return self._count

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
        """One control period (module docstring); returns ``tau`` (n,) [rad/s].

        Args:
            t: Time [s], increasing.
            q: Active (n,) or full (nq,) joint positions.
            x: Measured point (3,) [m] in the measurement frame (all three components, whatever
                the task axes), or None when missing.
            x_desired: Desired task vector (m,) (position rows [m]; orientation rows ignored).
            xd_dot: Desired velocity (m,) [m/s, rad/s].
            rotation, rotation_desired: Measured and desired orientation (3, 3) for pose tasks.

        Raises:
            InvalidArgument: Time not increasing, wrong shapes, non-finite values.
        """
        t = float(t)
        if not math.isfinite(t) or (self._last_t is not None and not t > self._last_t):
            raise InvalidArgument(
                "t", f"time must be finite and increase: {t} after {self._last_t}"
            )
        q_arr = as_floats(q, "q")
        q_full = q_arr if q_arr.shape == (self._nq,) else self.task.configuration(q_arr)
        xd = as_floats(x_desired, "x_desired")
        xd_dot = as_floats(xd_dot, "xd_dot")
        m = self.task.dim
        if xd.shape != (m,) or xd_dot.shape != (m,):
            raise InvalidArgument("x_desired", f"need ({m},) desired position and velocity")
        x_m = self._eye3[0] if x is None else as_floats(x, "x")
        if x_m.shape != (3,):
            raise InvalidArgument("x", f"the measured point has 3 components, got {x_m.shape}")
        R = self._eye3 if rotation is None else as_floats(rotation, "rotation")
        R_d = (
            self._eye3
            if rotation_desired is None
            else as_floats(rotation_desired, "rotation_desired")
        )
        if self._orientation and (rotation is None or rotation_desired is None):
            raise InvalidArgument(
                "rotation", "a pose task needs the measured and desired rotations"
            )
        if R.shape != (3, 3) or R_d.shape != (3, 3):
            raise InvalidArgument("rotation", "need finite (3, 3) rotations")
        # every value check in one compiled call; numpy only words the error
        status = geometric_inputs(q_full, x_m, xd, xd_dot, R, R_d, self._orientation)
        if status == INPUTS_BAD:
            self._input_error(q_full, xd, xd_dot, R, R_d)
        measured = x is not None and status == INPUTS_OK
        J6, K, H = self.linearization.pinocchio_pass(q_full)
        status = geometric_step(self._struct, t, J6, K, H, x_m, R, measured, xd, xd_dot, R_d)
        while status == NEED_GROW:
            self.estimator.grow_ring()
            self._struct = geometric_struct(self.arrays)
            status = geometric_step(self._struct, t, J6, K, H, x_m, R, measured, xd, xd_dot, R_d)
        self._last_t = t
        if measured:
            self._keep(t, q_full, x_m, R)
        if self._pending is not None:
            self._rebuild_some()
        elif t - self._last_checked >= self.relinearization.min_interval:
            self._last_checked = t
            self._maybe_relinearize()
        tau = self.arrays.tau.copy()
        if self._velocity_limit is not None:
            np.clip(tau, -self._velocity_limit, self._velocity_limit, out=tau)
        return tau

    def _input_error(
        self, q: np.ndarray, xd: np.ndarray, xd_dot: np.ndarray, R: np.ndarray, R_d: np.ndarray
    ) -> None:
        """Raise the :class:`InvalidArgument` for inputs :func:`geometric_inputs` refused."""
        if not np.all(np.isfinite(q)):
            raise InvalidArgument("q", f"non-finite joint positions: {q}")
        if not (np.all(np.isfinite(xd)) and np.all(np.isfinite(xd_dot))):
            raise InvalidArgument("x_desired", "non-finite desired position or velocity")
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(R_d))):
            raise InvalidArgument("rotation", "need finite (3, 3) rotations")
        check_rotations(R, R_d)
        raise AssertionError("geometric_inputs refused valid inputs")  # pragma: no cover

    # ------------------------------------------------------------ re-linearisation
    def _keep(self, t: float, q: np.ndarray, x: np.ndarray, R: np.ndarray) -> None:
        """Add a reservoir point every ``record_interval`` (every ``stride``-th when thinned)."""
        relin = self.relinearization
        if t - self._last_kept < relin.record_interval - 1e-12:
            return
        self._last_kept = t
        self._seen += 1
        if self._seen % self._stride:
            return
        k = self._count
        self._q[k], self._x[k], self._R[k] = q, x, R
        self._count += 1
        if self._count == relin.reservoir:  # thin: keep every other point
            half = self._count // 2
            for array in (self._q, self._x, self._R):
                array[:half] = array[: 2 * half : 2].copy()
            self._count = half
            self._stride *= 2
            if self._pending is not None:  # its indices moved: start it again
                self._start_rebuild(self._pending[0])

    def _maybe_relinearize(self) -> None:
        theta = self.estimator.arrays.phi
        if self._count == 0 or np.max(np.abs(theta - self.linearization.theta)) <= (
            self.relinearization.threshold
        ):
            return
        self.relinearize()

    def _first_order_error(self, lin: Linearization) -> tuple[float, float]:
        """``(largest error, residual RMS)`` [m, weighted rad] of the first-order models the
        information holds, at ``lin.theta``: ``|f(q; theta) - f(q; theta_h) - Y(q; theta_h)
        (theta - theta_h)|`` on probe points of the reservoir, for the two held linearisations
        farthest from ``theta``; and the RMS of those points' residuals at ``theta``."""
        step = max(1, self._count // self.relinearization.probes)
        held = sorted(self._held, key=lambda h: -float(np.max(np.abs(lin.theta - h.theta))))[:2]
        worst, squares = 0.0, []
        for k in range(0, self._count, step):
            q, x, R = self._q[k], self._x[k], self._R[k]
            Y, x_net = self._net(q, x, R, lin)
            exact = x_net - Y @ lin.theta  # residual at theta
            squares.append(float(exact @ exact) / exact.size)
            for h in held:
                Yh, x_net_h = self._net(q, x, R, h)
                worst = max(worst, float(np.max(np.abs(exact - (x_net_h - Yh @ lin.theta)))))
        return worst, float(np.sqrt(np.mean(squares))) if squares else 0.0

    def _net(
        self, q: np.ndarray, x: np.ndarray, R: np.ndarray, lin: Linearization
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(Y, x_net)`` of a measured sample at ``lin`` on the task rows (numpy)."""
        m = lin.evaluate(q)
        rows = list(self.task.rows)
        Y = m.Y[rows].copy()
        r = np.empty(len(rows))
        rot = pin.log3(R @ m.R.T) if self._orientation else None
        w = self.orientation_weight
        for k, row in enumerate(rows):
            if row < 3:
                r[k] = x[row] - m.x[row]
            else:
                assert rot is not None
                r[k] = w * rot[row - 3]
                Y[k] *= w
        return Y, r + Y @ lin.theta

    def relinearize(self) -> None:
        """Linearise the model at the current estimate (module docstring): keep the information
        if its first-order models still hold there, else start rebuilding it from the reservoir
        (:meth:`_rebuild_some` finishes the rebuild over the next steps)."""
        lin = self.geometry.linearize(self.estimator.phi_hat)
        error, residual = self._first_order_error(lin)
        relin = self.relinearization
        self.relinearizations += 1
        if error > max(relin.refresh, relin.refresh_ratio * residual):
            self._start_rebuild(lin)
            return
        a = self.estimator.arrays
        self.estimator.restart_information(a.S.copy(), a.b.copy(), int(a.stack_counts[0]))
        self._install(self.arrays, lin)
        self._held.append(lin)

    def _start_rebuild(self, lin: Linearization) -> None:
        p = self.geometry.size
        arrays = GeometricArrays.allocate(
            self.arrays.estimator, self.arrays.rows, self.arrays.vcols, p, lin.model.nv
        )
        arrays.config[:] = self.arrays.config
        self._install(arrays, lin)
        self._pending = (lin, arrays, np.zeros((p, p)), np.zeros(p))
        self._pending_struct = geometric_struct(arrays)
        self._pending_next = 0
        self._no_J6 = np.empty((self.relinearization.chunk, 6, 0))
        lin.frame_passes(self._q[:1])  # builds (and checks) the compiled passes in this step

    def _rebuild_some(self) -> None:
        """Re-linearise the next ``chunk`` reservoir points; switch when all are done."""
        assert self._pending is not None
        lin, _, S, b = self._pending
        start, stop = (
            self._pending_next,
            min(self._count, self._pending_next + self.relinearization.chunk),
        )
        if stop > start:
            # the chunk's poses and regressors in one compiled call (no q-Jacobians needed)
            Hs, Ks = lin.frame_passes(self._q[start:stop])
            accumulate_points(
                self._pending_struct, self._no_J6[: stop - start], Ks, Hs, self._x[start:stop],
                self._R[start:stop], S, b,
            )  # fmt: skip
            self._pending_next = stop
        if self._pending_next >= self._count:
            self.estimator.restart_information(S, b, self._count)
            self._install(self.arrays, lin)
            self._held = [lin]
            self._pending = None
            self.refreshes += 1
