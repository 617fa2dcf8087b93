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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from adaptkin.control.controller import AdaptiveController, ControllerSettings
from adaptkin.control.law import null_space_reference
from adaptkin.estimation.windows import window_for_period
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.trajectories import Trajectory

#: Most samples a run records by default (:attr:`Experiment.record_stride`): 100 s at 1 kHz;
#: a 600 s run records every 6th step.
MAX_RECORDED = 100_001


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
        seed: Seed of the noise (and of the glitches, from a stream of their own).
        glitch_rate: Fraction of the samples whose measured position is a tracker glitch, in
            ``[0, 1)``; 0 (default) draws nothing, so the noise is that of a run without.
        glitch_size: Glitch magnitude [m]: each glitch adds ``glitch_size * U(1, 3)`` in a random
            direction to the position rows of one sample (as
            :class:`adaptkin.sim.simulated_log.SensorModel` outliers).
        phi_reference: What the estimate should converge to (p,) [m], recorded as ``phi_true``;
            default: the selected parameters read from the true arm. When only base parameters
            are estimated, their identifiable combinations
            (:meth:`adaptkin.calibration.identifiability.IdentifiabilityReport.base_values`).
        check_identifiable: Refuse a selection the task cannot identify (the rule of
            :func:`adaptkin.arms.setup.arm_experiment`, which estimates only the base
            parameters): the rank of the stacked position regressor over the same 200 seeded
            configurations as ``arm_experiment``
            (:func:`adaptkin.calibration.identifiability.analyse`) must be ``p``.
            False skips the check (the estimate then converges only to some point of the set
            that explains the data, not to the true values).
        record_rate: Rate [Hz] of the recorded samples (every ``round(rate / record_rate)``-th
            control step, and the last); default: every step up to :data:`MAX_RECORDED`
            samples, fewer for longer runs (:attr:`record_stride`). The controller runs at
            ``rate`` whatever is recorded.
        joint_glitches: Encoder glitches ``(time [s], active joint index, offset [rad or m])``:
            at the control step nearest ``time`` the controller is given that joint's position
            plus the offset (the arm and the tracker are not affected).
        null_gain: ``K_n`` [1/s] of the null-space motion of a redundant task.

    Raises:
        NotIdentifiable: With ``check_identifiable``, the selection is not identifiable; the
            message names the base parameters to estimate instead.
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
    check_identifiable: bool = True
    glitch_rate: float = 0.0
    glitch_size: float = 0.01
    record_rate: float | None = None
    joint_glitches: Sequence[tuple[float, int, float]] = ()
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
        if self.record_rate is not None and not (
            np.isfinite(self.record_rate) and 0 < self.record_rate <= self.rate
        ):
            raise InvalidArgument(
                "record_rate", f"must be in (0, rate = {self.rate}] Hz, got {self.record_rate}"
            )
        if not np.isfinite(self.noise_std) or self.noise_std < 0:
            raise InvalidArgument("noise_std", f"must be >= 0 m, got {self.noise_std}")
        if not 0 <= self.glitch_rate < 1:
            raise InvalidArgument("glitch_rate", f"must be in [0, 1), got {self.glitch_rate}")
        if not np.isfinite(self.glitch_size) or self.glitch_size < 0:
            raise InvalidArgument("glitch_size", f"must be >= 0 m, got {self.glitch_size}")
        q0 = self.task.active(self.task.q_locked) if self.q0 is None else self.q0
        self.q0 = np.asarray(q0, dtype=float)
        self.task.configuration(self.q0)  # validates the shape
        self.true_frame_id = self.true_robot.frame_id(self.task.frame)
        if self.check_identifiable:
            self._check_identifiable()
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

    def _check_identifiable(self) -> None:
        from adaptkin.calibration.identifiability import analyse

        report = analyse(self.nominal, self.parameters, self.task, seed=self.seed)
        if report.rank == len(self.parameters):
            return
        raise NotIdentifiable(
            f"the task (frame {self.task.frame!r}, axes {','.join(self.task.axes)}, joints "
            f"{','.join(self.task.joints)}) identifies {report.rank} combinations of the "
            f"{len(self.parameters)} selected parameters; base parameters: "
            + ", ".join(report.base_parameters),
            report.unidentifiable,
            hint="estimate the base parameters instead, as adaptkin.arms.setup.arm_experiment "
            "does: report = adaptkin.calibration.identifiability.analyse(nominal, parameters, "
            "task), ParameterSet(nominal, report.base_parameters), phi_reference="
            "report.base_values(phi_true, parameters.nominal) (check_identifiable=False runs "
            "anyway)",
        )

    @property
    def phi_true(self) -> np.ndarray:
        """True values of the selected parameters [m]: ``phi_reference``, or read from the arm."""
        if self.phi_reference is not None:
            return self.parameters.check(self.phi_reference, "phi_reference").copy()
        return self.parameters.read(self.true_robot.model)

    @property
    def effective_settings(self) -> ControllerSettings:
        """The settings the run uses: ``settings`` with the window lengthened to
        :data:`~adaptkin.estimation.windows.WINDOW_PERIODS` control periods when it is shorter
        (:func:`~adaptkin.estimation.windows.window_for_period`), so that windows, and the
        absolute points offered at their ends, form at any rate."""
        window = window_for_period(self.settings.window, 1.0 / self.rate)
        if window == self.settings.window:
            return self.settings
        return replace(self.settings, window=window)

    @property
    def record_stride(self) -> int:
        """Control steps per recorded sample: ``rate / record_rate`` rounded, or by default 1,
        raised so that at most :data:`MAX_RECORDED` samples are recorded."""
        steps = int(round(self.duration * self.rate)) + 1
        if self.record_rate is None:
            return max(1, math.ceil(steps / MAX_RECORDED))
        return max(1, int(round(self.rate / self.record_rate)))

    def controller(self) -> AdaptiveController:
        """A fresh controller for this experiment (with :attr:`effective_settings`)."""
        return AdaptiveController(
            self.nominal, self.parameters, self.task, self.effective_settings, self.phi_initial
        )

    def glitches(self, steps: int, n_position: int) -> np.ndarray | None:
        """The glitch added to each sample's position rows (steps, n_position) [m], or None
        without glitches; seeded by ``seed`` on a stream apart from the noise's."""
        if self.glitch_rate == 0 or n_position == 0:
            return None
        rng = np.random.default_rng([self.seed, 1])
        hit = rng.uniform(size=steps) < self.glitch_rate
        direction = rng.normal(size=(steps, n_position))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        size = self.glitch_size * rng.uniform(1.0, 3.0, size=steps)
        return np.where(hit[:, None], size[:, None] * direction, 0.0)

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
        stride = self.record_stride
        recorded = np.unique(np.append(np.arange(0, steps, stride), steps - 1))
        K = len(recorded)
        m, n, p = task.dim, task.n_joints, len(self.parameters)
        rows = np.array(task.rows)
        position = rows < 3
        orientation = ~position
        rng = np.random.default_rng(self.seed)
        rec = {
            "t": recorded * dt,
            "x": np.empty((K, m)),
            "x_desired": np.empty((K, m)),
            "e": np.empty((K, m)),
            "tau": np.empty((K, n)),
            "q": np.empty((K, model.nq)),
            "phi_hat": np.empty((K, p)),
            "lambda_min": np.empty(K),
            "sigma_min": np.empty(K),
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
        tracker_glitches = self.glitches(steps, n_position)
        times = (np.arange(steps) * dt).tolist()
        slot = np.full(steps, -1, dtype=np.int64)
        slot[recorded] = np.arange(K)
        slots = slot.tolist()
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
        encoder_glitches: dict[int, np.ndarray] = {}
        for time, joint, offset in self.joint_glitches:
            step = int(round(time * self.rate))
            delta = encoder_glitches.setdefault(step, np.zeros(model.nq))
            delta[task.q_indices[joint]] += offset  # a continuous joint: its cos slot (garbage)
        for k in range(steps):
            t = times[k]
            q_measured = q + encoder_glitches[k] if k in encoder_glitches else q
            pin.forwardKinematics(model, data, q)
            pose = pin.updateFramePlacement(model, data, frame_id)
            x = np.zeros(m)
            x[position_rows] = pose.translation[position_axes]
            if noise_std > 0:
                x[position_rows] += rng.normal(0.0, noise_std, size=n_position)
            if tracker_glitches is not None:
                x[position_rows] += tracker_glitches[k]
            if observe is not None:
                observe(t, controller)
            xd, xd_dot = trajectory.sample(t)
            if redundant:
                q_r, qdot_r = trajectory.joint_sample(t)  # type: ignore[attr-defined]
                z = null_space_reference(task.active(q), q_r, qdot_r, self.null_gain)
            if has_orientation:
                R_d = trajectory.rotation(t)  # type: ignore[attr-defined]
                if redundant:
                    tau = controller.step(t, q_measured, x, xd, xd_dot, pose.rotation, R_d, z)
                else:
                    tau = controller.step(t, q_measured, x, xd, xd_dot, pose.rotation, R_d)
                x[orientation_rows] = pin.log3(pose.rotation)[orientation_axes]
                xd = xd.copy()
                xd[orientation_rows] = pin.log3(R_d)[orientation_axes]
            else:
                tau = (
                    controller.step(t, q_measured, x, xd, xd_dot, None, None, z)
                    if redundant
                    else controller.step(t, q_measured, x, xd, xd_dot)
                )
            j = slots[k]
            if j >= 0:
                r_e[j] = controller.last_error
                r_x[j] = x
                r_xd[j] = xd
                r_tau[j] = tau
                r_q[j] = q
                r_phi[j] = controller.phi_hat
                r_lambda[j] = controller.stack.lambda_min
                r_sigma[j] = controller.last_sigma_min
            if callback is not None:
                callback(t, q, controller.phi_hat)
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
            information=self.settings.information,
            **rec,
        )
