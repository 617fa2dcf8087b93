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
(:class:`adaptkin.control.rebuild.Rebuild`: at least ``chunk`` points a step, at most
``rebuild_steps`` steps), so that no step pays for it whole; the estimate follows the old
information until the new one is complete, then both the model and the information switch.

**Control law (6)** uses the Jacobian of the measured point of the model at ``theta_L``
(:class:`adaptkin.model.geometric_model.Linearization`, which includes the base and the
marker), damped near singularities; on a redundant task (more joints than task axes) its
damped pseudo-inverse with a null-space motion, ``tau = z + J^+ (xd_dot + K_e e - J z)``,
``J^+ = J^T (J J^T + lambda^2 I)^-1`` (:func:`adaptkin.control.law.redundant_solve`; ``z`` the
caller's ``null_velocity``). The tracking term ``-Gamma W^T e`` of update law (11) is
left out (``W = 0``): for nonlinear parameters its ``W`` is the derivative of the Jacobian with
respect to ``theta``; the learning term alone identifies, and the tracking error converges
through ``K_e`` as ``Jhat`` does.

Orientation rows of a pose task carry information here (rotations are parameters): the
residual ``log3(R_measured R(q; theta_L)^T)`` [rad], weighted by ``w_R`` [m/rad], is ``x - c``
on those rows, in the measurement frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from adaptkin._kernels.geometric_state import GeometricArrays, geometric_struct
from adaptkin._kernels.geometric_step import NEED_GROW, geometric_step
from adaptkin._kernels.state_dict import arrays_from_dict, arrays_to_dict
from adaptkin.checks import as_vector
from adaptkin.control import geometric_state as saved
from adaptkin.control.inputs import geometric_inputs, null_space_velocity
from adaptkin.control.rebuild import Rebuild, install_maps
from adaptkin.control.relinearization import RelinearizationSettings, first_order_error
from adaptkin.control.reservoir import Reservoir
from adaptkin.control.settings import ControllerSettings, settings_from_json
from adaptkin.estimation.estimator import Estimator
from adaptkin.exceptions import InvalidArgument, StateFileError
from adaptkin.io.state_file import read_state_file, write_state_file
from adaptkin.model.geometric_model import GeometricModel, Linearization
from adaptkin.model.task import Task

__all__ = ["GeometricController", "RelinearizationSettings"]  # (the settings re-exported)


class GeometricController:
    """Streaming controller and estimator of the full geometric model (module docstring).

    Args:
        geometry: The model with its selected parameters.
        task: Task on ``geometry.robot`` (axes in the measurement frame): square, or
            redundant (more joints than axes: the damped pseudo-inverse with a null-space
            motion, as :func:`adaptkin.control.law.redundant_solve`).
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
        if task.dim > task.n_joints:
            raise InvalidArgument(
                "task",
                f"{task.dim} task axes but {task.n_joints} joints: control law (6) needs at "
                "least as many joints as axes",
            )
        self._redundant = task.n_joints > task.dim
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
        self.reservoir = Reservoir(self.relinearization.reservoir, self._nq)
        self._last_checked = -np.inf
        self._held: list[Linearization] = [self.linearization]
        self._pending: Rebuild | None = None
        self.relinearizations = 0
        self.refreshes = 0
        self._last_t: float | None = None

    def _install(self, arrays: GeometricArrays, lin: Linearization) -> None:
        """Make ``lin`` the linearisation of ``arrays`` (and of the step, for the main arrays)."""
        install_maps(arrays, lin)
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
    def rebuilding(self) -> bool:
        """Whether a rebuild of the information is in progress (the estimate follows the old
        information until it ends, at most ``rebuild_steps`` steps after it started)."""
        return self._pending is not None

    @property
    def reservoir_size(self) -> int:
        """Points kept for re-linearisation."""
        return self.reservoir.count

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
        """One control period (module docstring); returns ``tau`` (n,) [rad/s].

        Args:
            t: Time [s], increasing.
            q: Active (n,) or full (nq,) joint positions.
            x: Measured point (3,) [m] in the measurement frame (all three components, whatever
                the task axes), or None when missing.
            x_desired: Desired task vector (m,) (position rows [m]; orientation rows ignored).
            xd_dot: Desired velocity (m,) [m/s, rad/s].
            rotation, rotation_desired: Measured and desired orientation (3, 3) for pose tasks.
            null_velocity: Redundant tasks: ``z`` (n,) [rad/s], whose null-space part is
                added, ``tau = z + J^+ (xd_dot + K_e e - J z)`` (None: zero); a square task
                takes None.

        Raises:
            InvalidArgument: Time not increasing, wrong shapes, non-finite values, a null-space
                velocity for a square task.
        """
        t, q_full, x_m, measured, xd, xd_dot, R, R_d = geometric_inputs(
            self.task, self._nq, self._orientation, self._last_t, t, q, x, x_desired, xd_dot,
            rotation, rotation_desired,
        )  # fmt: skip
        if self._redundant or null_velocity is not None:
            null_space_velocity(self.task, null_velocity, self.arrays.scratch_null)
        J6, K, H = self.linearization.step_pass(q_full, self.arrays.scale_values)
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

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to resume bit for bit (:mod:`adaptkin.control.geometric_state`)."""
        p, pending = self.geometry.size, self._pending
        return {
            **saved.identity(self), **arrays_to_dict(self.arrays, "arrays."),
            **self.reservoir.state_dict(),
            "held_theta": np.array([h.theta for h in self._held]).reshape(-1, p),
            "pending_theta": pending.lin.theta.copy() if pending else np.zeros(p),
            "pending_S": pending.S.copy() if pending else np.zeros((p, p)),
            "pending_b": pending.b.copy() if pending else np.zeros(p),
            "counters": np.array([self.relinearizations, self.refreshes,
                                  pending.next if pending else 0, pending is not None,
                                  pending.steps if pending else 0], dtype=np.int64),
            "times": np.array([np.nan if self._last_t is None else self._last_t,
                               self._last_checked]),
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict` of a controller with the same names and settings.

        Raises:
            InvalidArgument: It belongs to another controller, or a field is missing, of
                another shape or not finite (nothing is changed then).
        """
        saved.check_identity(saved.identity(self), state)
        p = self.geometry.size
        shapes = {
            "arrays.lin_theta": (p,), "held_theta": (-1, p), "pending_theta": (p,),
            "pending_S": (p, p), "pending_b": (p,), "counters": (-1,), "times": (2,),
        }  # fmt: skip
        for key, shape in shapes.items():
            size = np.shape(state.get(key, ()))
            if len(size) != len(shape) or any(a not in (-1, b) for a, b in zip(shape, size)):  # noqa: B905
                raise InvalidArgument("state", f"{key} missing or of shape {size}")
            if key.endswith(("theta", "_S", "_b")) and not np.all(np.isfinite(state[key])):
                raise InvalidArgument("state", f"{key} holds non-finite values")
        if len(state["counters"]) not in (4, 5):  # 4: files written before rebuild_steps
            raise InvalidArgument("state", f"counters of length {len(state['counters'])}, not 5")
        lin = self.geometry.linearize(np.asarray(state["arrays.lin_theta"], dtype=float))
        estimator = Estimator(self.estimator.settings, self._initial, self.task.dim)
        arrays = GeometricArrays.allocate(estimator.arrays, self.arrays.rows, self.arrays.vcols,
                                          p, self.geometry.robot.model.nv)  # fmt: skip
        self._install(arrays, lin)
        problems = arrays_from_dict(arrays, saved.with_scale_fields(state, arrays), "arrays.")
        if problems:
            raise InvalidArgument("state", "; ".join(problems))
        reservoir = Reservoir(self.relinearization.reservoir, self._nq)
        reservoir.load_state_dict(state)
        estimator.load_state_dict(arrays_to_dict(arrays.estimator))
        self.estimator, self.arrays, self.reservoir = estimator, arrays, reservoir
        self._initial = estimator.phi_initial
        self._install(arrays, lin)
        self._held = [self.geometry.linearize(theta) for theta in state["held_theta"]]
        counts, times = state["counters"], state["times"]
        self.relinearizations, self.refreshes = int(counts[0]), int(counts[1])
        self._last_t = None if np.isnan(times[0]) else float(times[0])
        self._last_checked, self._pending = float(times[1]), None
        if counts[3]:
            self._start_rebuild(self.geometry.linearize(state["pending_theta"]))
            assert self._pending is not None
            self._pending.S[:], self._pending.b[:] = state["pending_S"], state["pending_b"]
            self._pending.next = int(counts[2])
            self._pending.steps = int(counts[4]) if len(counts) == 5 else 0

    def save(self, path: str | Path) -> Path:
        """Write :meth:`state_dict` to an ``.npz`` file (exact floats)."""
        return write_state_file(path, self.state_dict())

    @classmethod
    def load(cls, path: str | Path, geometry: GeometricModel, task: Task) -> GeometricController:
        """Rebuild a controller saved with :meth:`save` (settings taken from the file).

        Raises:
            StateFileError: The file cannot be read or is not a full-model controller state.
            InvalidArgument: It belongs to another model, task or settings.
        """
        state = read_state_file(path, required=saved.IDENTITY)
        try:
            settings = settings_from_json(str(state["settings"]))
            relinearization = saved.relinearization_of(state)
            weight, interval = float(state["orientation_weight"]), float(state["update_interval"])
            initial = np.asarray(state["arrays.estimator.phi_initial"], dtype=float)
        except (ValueError, TypeError, KeyError) as error:
            raise StateFileError(str(path), f"unreadable settings ({error})") from None
        controller = cls(geometry, task, settings, relinearization, initial, weight, interval)
        controller.load_state_dict(state)
        return controller

    # ------------------------------------------------------------ re-linearisation
    def _keep(self, t: float, q: np.ndarray, x: np.ndarray, R: np.ndarray) -> None:
        """Offer a measured sample to the reservoir; a rebuild in progress starts again when
        the reservoir was thinned (its indices moved)."""
        thinned = self.reservoir.offer(t, q, x, R, self.relinearization.record_interval)
        if thinned and self._pending is not None:
            self._start_rebuild(self._pending.lin)

    def _maybe_relinearize(self) -> None:
        theta = self.estimator.arrays.phi
        if self.reservoir.count == 0 or np.max(np.abs(theta - self.linearization.theta)) <= (
            self.relinearization.threshold
        ):
            return
        self.relinearize()

    def relinearize(self) -> None:
        """Linearise the model at the current estimate (module docstring): keep the information
        if its first-order models still hold there, else start rebuilding it from the reservoir
        (:meth:`_rebuild_some` finishes the rebuild over the next steps)."""
        lin = self.geometry.linearize(self.estimator.phi_hat)
        error, residual = first_order_error(
            lin, self._held, self.reservoir, self.relinearization.probes, self.task.rows,
            self.orientation_weight,
        )  # fmt: skip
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
        self._pending = Rebuild(lin, self.arrays, self.reservoir.q[:1])

    def _rebuild_some(self) -> None:
        """Advance the rebuild (:meth:`adaptkin.control.rebuild.Rebuild.advance`); switch the
        model and the information when every point is in."""
        rebuild, relin = self._pending, self.relinearization
        assert rebuild is not None
        if rebuild.advance(self.reservoir, relin.chunk, relin.rebuild_steps):
            self.estimator.restart_information(rebuild.S, rebuild.b, self.reservoir.count)
            self._install(self.arrays, rebuild.lin)
            self._held = [rebuild.lin]
            self._pending = None
            self.refreshes += 1
