"""Closed-loop simulation: a true arm driven by the adaptive controller built on a nominal model.

Build an :class:`Experiment` (a plain object you can inspect), then :meth:`Experiment.run` it.
Each control period ``dt = 1 / rate``: the controller sees only the joint positions ``q``, the
measured task-frame position ``x`` of the *true* arm (plus optional Gaussian noise) and the
desired trajectory; its command ``tau`` is held for ``dt`` (zero-order hold) and the true arm's
joints integrate it exactly, ``q+ = q (+) tau dt``.

A redundant task (more active joints than task axes) runs the pseudo-inverse law with a
null-space motion that follows the trajectory's joint reference, ``z = qdot_r + K_n (q_r - q)``
(:func:`adaptkin.control.law.null_space_reference`, ``K_n = null_gain``): the trajectory must
then provide ``joint_sample(t) -> (q_r, qdot_r)`` (as :class:`JointExcitation` does). A
trajectory with ``observe(t, controller)`` (an active excitation) is called before each sample.

Orientation axes: the controller also gets the true frame's measured rotation and the
trajectory's ``rotation(t)``; ``run.npz`` stores, on those rows, the world rotation vectors
``log3(R)`` (``x``) and ``log3(R_d)`` (``x_desired``), and ``e`` is the controller's error
``log3(R_d R^T)``. Measurement noise is added to positions only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from adaptkin.control.controller import AdaptiveController, ControllerSettings
from adaptkin.control.law import null_space_reference
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.trajectories import Trajectory


@dataclass
class Experiment:
    """Everything a simulated identification run needs.

    Attributes:
        nominal: The nominal robot (structure and ``phi_0``).
        true_robot: The simulated real arm (same joint structure as ``nominal``).
        parameters: Selected parameters, built on ``nominal``.
        task: The task: square, or redundant (more joints than axes).
        trajectory: Desired trajectory.
        settings: Controller gains and choices.
        q0: Initial active-joint positions (n,) [rad]; default: the task's ``q_locked`` entries.
        phi_initial: Initial estimate (p,) [m]; default: nominal values.
        duration: Simulated time [s].
        rate: Control rate [Hz].
        noise_std: Standard deviation of the position measurement noise [m].
        seed: Seed of the noise.
        phi_reference: What the estimate should converge to (p,) [m], recorded as ``phi_true``;
            default: the selected parameters read from the true arm. When only base parameters
            are estimated, their identifiable combinations
            (:meth:`adaptkin.calibration.identifiability.IdentifiabilityReport.base_values`).
        null_gain: ``K_n`` [1/s] of the null-space motion of a redundant task.
    """

    nominal: Robot
    true_robot: Robot
    parameters: ParameterSet
    task: Task
    trajectory: Trajectory
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    q0: np.ndarray | None = None
    phi_initial: np.ndarray | None = None
    duration: float = 20.0
    rate: float = 1000.0
    noise_std: float = 0.0
    seed: int = 0
    phi_reference: np.ndarray | None = None
    null_gain: float = 2.0

    def __post_init__(self) -> None:
        if self.true_robot.model.nq != self.nominal.model.nq:
            raise InvalidArgument(
                "true_robot",
                f"has nq={self.true_robot.model.nq}, the nominal robot nq={self.nominal.model.nq}; "
                "they must share their joint structure",
            )
        for name, value in (("duration", self.duration), ("rate", self.rate)):
            if not np.isfinite(value) or value <= 0:
                raise InvalidArgument(name, f"must be > 0, got {value}")
        if self.duration * self.rate < 1:
            raise InvalidArgument(
                "duration",
                f"{self.duration} s is shorter than one control period (1/rate = "
                f"{1 / self.rate} s)",
            )
        if not np.isfinite(self.noise_std) or self.noise_std < 0:
            raise InvalidArgument("noise_std", f"must be >= 0 m, got {self.noise_std}")
        q0 = self.task.active(self.task.q_locked) if self.q0 is None else self.q0
        self.q0 = np.asarray(q0, dtype=float)
        self.task.configuration(self.q0)  # validates the shape
        self.true_frame_id = self.true_robot.frame_id(self.task.frame)
        if self.task.has_orientation and not hasattr(self.trajectory, "rotation"):
            raise InvalidArgument(
                "trajectory",
                f"task axes {','.join(self.task.axes)} include orientation; the trajectory must "
                "provide rotation(t) (e.g. JointExcitation)",
            )
        if self.task.n_joints > self.task.dim and not hasattr(self.trajectory, "joint_sample"):
            raise InvalidArgument(
                "trajectory",
                f"the task is redundant ({self.task.n_joints} joints, {self.task.dim} axes); the "
                "trajectory must provide joint_sample(t), the null space's joint reference "
                "(e.g. JointExcitation)",
            )

    @property
    def phi_true(self) -> np.ndarray:
        """True values of the selected parameters [m]: ``phi_reference``, or read from the arm."""
        if self.phi_reference is not None:
            return self.parameters.check(self.phi_reference, "phi_reference").copy()
        return self.parameters.read(self.true_robot.model)

    def controller(self) -> AdaptiveController:
        """A fresh controller for this experiment."""
        return AdaptiveController(
            self.nominal, self.parameters, self.task, self.settings, self.phi_initial
        )

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
    ) -> RunResult:
        """Simulate and return the record.

        Args:
            progress: Called with the fraction done (0..1) about a hundred times.
            callback: Called every control step with ``(t [s], q (nq,), phi_hat (p,))`` after the
                controller's step (e.g. :class:`adaptkin.views.live.LiveView`, which decimates).
        """
        controller = self.controller()
        task, model = self.task, self.true_robot.model
        data = model.createData()
        dt = 1.0 / self.rate
        steps = int(round(self.duration * self.rate)) + 1
        m, n, p = task.dim, task.n_joints, len(self.parameters)
        rows = np.array(task.rows)
        position = rows < 3
        orientation = ~position
        rng = np.random.default_rng(self.seed)
        rec = {
            "t": np.arange(steps) * dt,
            "x": np.empty((steps, m)),
            "x_desired": np.empty((steps, m)),
            "e": np.empty((steps, m)),
            "tau": np.empty((steps, n)),
            "q": np.empty((steps, model.nq)),
            "phi_hat": np.empty((steps, p)),
            "lambda_min": np.empty(steps),
            "sigma_min": np.empty(steps),
        }
        q = task.configuration(self.q0)
        v = np.zeros(model.nv)
        v_idx = list(task.v_indices)
        every = max(1, steps // 100)
        # loop invariants hoisted: indices, flags and the record's arrays
        position_rows = np.flatnonzero(position)
        position_axes = rows[position]
        orientation_rows = np.flatnonzero(orientation)
        orientation_axes = rows[orientation] - 3
        has_orientation = bool(orientation.any())
        n_position = int(position.sum())
        frame_id, noise_std, trajectory = self.true_frame_id, self.noise_std, self.trajectory
        times = rec["t"].tolist()
        redundant = task.n_joints > task.dim
        observe = getattr(trajectory, "observe", None)
        z = None
        r_e, r_x, r_xd, r_tau = rec["e"], rec["x"], rec["x_desired"], rec["tau"]
        r_q, r_phi, r_lambda, r_sigma = (
            rec["q"],
            rec["phi_hat"],
            rec["lambda_min"],
            rec["sigma_min"],
        )
        for k in range(steps):
            t = times[k]
            pin.forwardKinematics(model, data, q)
            pose = pin.updateFramePlacement(model, data, frame_id)
            x = np.zeros(m)
            x[position_rows] = pose.translation[position_axes]
            if noise_std > 0:
                x[position_rows] += rng.normal(0.0, noise_std, size=n_position)
            if observe is not None:
                observe(t, controller)
            xd, xd_dot = trajectory.sample(t)
            if redundant:
                q_r, qdot_r = trajectory.joint_sample(t)  # type: ignore[attr-defined]
                z = null_space_reference(task.active(q), q_r, qdot_r, self.null_gain)
            if has_orientation:
                R_d = trajectory.rotation(t)  # type: ignore[attr-defined]
                if redundant:
                    tau = controller.step(t, q, x, xd, xd_dot, pose.rotation, R_d, z)
                else:
                    tau = controller.step(t, q, x, xd, xd_dot, pose.rotation, R_d)
                x[orientation_rows] = pin.log3(pose.rotation)[orientation_axes]
                xd = xd.copy()
                xd[orientation_rows] = pin.log3(R_d)[orientation_axes]
            else:
                tau = (
                    controller.step(t, q, x, xd, xd_dot, None, None, z)
                    if redundant
                    else controller.step(t, q, x, xd, xd_dot)
                )
            r_e[k] = controller.last_error
            r_x[k] = x
            r_xd[k] = xd
            r_tau[k] = tau
            r_q[k] = q
            r_phi[k] = controller.phi_hat
            r_lambda[k] = controller.stack.lambda_min
            r_sigma[k] = controller.last_sigma_min
            if callback is not None:
                callback(t, q, r_phi[k])
            v[v_idx] = tau
            q = pin.integrate(model, q, v * dt)
            if progress is not None and k % every == 0:
                progress(k / steps)
        if progress is not None:
            progress(1.0)
        return RunResult(
            phi_true=self.phi_true,
            phi_initial=controller.phi_initial,
            param_names=self.parameters.names,
            axes=list(task.axes),
            joints=list(task.joints),
            frame=task.frame,
            **rec,
        )
