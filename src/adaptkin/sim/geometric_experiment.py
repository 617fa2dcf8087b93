r"""A simulated online calibration of the full geometric model.

The true arm is the model at ``theta_true`` (origins, offsets, base and marker changed); a tracker
measures its marker (and, for pose tasks, its orientation) in the measurement frame, with
Gaussian noise ``noise_std`` [m] per axis and ``orientation_noise_std`` [rad] per axis (a
rotation ``Exp(n) R``). The desired trajectory is a joint excitation mapped through the
*nominal* model (``theta = 0``), so it is reachable: ``x_d(t) = x(q_exc(t); 0)``,
``xd_dot = J(q_exc; 0) qdot_exc``; an excitation with ``observe(t, controller)`` (the active
one) is called before each sample. The controller is
:class:`adaptkin.control.geometric_controller.GeometricController`; joint velocities are
integrated exactly over each control period (zero-order hold). A redundant task (more joints
than task axes) runs the pseudo-inverse law with the null-space motion following the
excitation's joints, ``z = qdot_exc + K_n (q_exc - q)`` (:func:`adaptkin.control.law.
null_space_reference`, ``K_n = null_gain``), as :class:`adaptkin.sim.experiment.Experiment`.

With ``true_compliance`` the true arm also gives way under its own weight: its joints are at
``q' = q + c tau_g(q)`` (``<joint>.compliance`` [rad/Nm], ``tau_g`` the nominal URDF's gravity
torques [Nm] at the measured ``q``, :mod:`adaptkin.model.compliance`; negative ``c``: the joint
yields to its load) when the tracker measures it. A compliance the model selects
(``<joint>.compliance`` in ``geometry``) is a parameter like the others, its true value in
``theta_true`` (which must then equal ``true_compliance``'s), estimated online; the others
deflect the true arm only (:attr:`GeometricExperiment.true_geometry`), and the batch fit on the
run's log finds them (``adaptkin identify --log run.npz --compliance``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.control.geometric_controller import GeometricController, RelinearizationSettings
from adaptkin.control.law import null_space_reference
from adaptkin.control.settings import ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.task import Task
from adaptkin.sim.fourier_excitation import FourierExcitation
from adaptkin.sim.trajectories import JointExcitation

__all__ = ["GeometricExperiment", "GeometricRun"]


@dataclass
class GeometricRun:
    """The record of a run (K samples, m task rows, p parameters).

    Attributes:
        t: Times (K,) [s].
        q: Configurations (K, nq).
        x: Measured points (K, 3) [m] (with noise).
        R: Measured orientations (K, 3, 3).
        e: Tracking errors (K, m) [m, rad].
        tau: Commands (K, n) [rad/s].
        theta: Estimates (K, p).
        theta_true: The true parameters (p,).
        names: Parameter names.
        relinearizations: Re-linearisations during the run.
        sigma_min: ``sigma_min(Jhat)`` per step (K,).
    """

    t: np.ndarray
    q: np.ndarray
    x: np.ndarray
    R: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    theta: np.ndarray
    theta_true: np.ndarray
    names: list[str]
    relinearizations: int
    sigma_min: np.ndarray

    @property
    def theta_final(self) -> np.ndarray:
        """The last estimate (p,)."""
        return self.theta[-1].copy()


@dataclass
class GeometricExperiment:
    """Everything a simulated full-model run needs (module docstring).

    Attributes:
        geometry: The model and selected parameters (nominal at ``theta = 0``).
        theta_true: The true arm (p,).
        task: Task on ``geometry.robot``: square, or redundant (more joints than axes).
        excitation: Joint excitation of the task's joints (``joint_sample(t)``).
        settings: Controller gains and the estimator's choices.
        relinearization: When the controller re-linearises.
        duration: Simulated time [s].
        rate: Control rate [Hz].
        noise_std: Position noise per axis [m].
        orientation_noise_std: Orientation noise per axis [rad]; default ``noise_std / 0.1``
            (the orientation weight's ratio).
        orientation_weight: ``w_R`` [m/rad] of the controller's information.
        seed: Seed of the noise.
        theta_initial: Initial estimate (p,); default zero. The desired path is the
            excitation's joints through the model at this estimate (what the user knows
            when planning: a tracker registration), so it starts where the arm is.
        estimated: The parameters the controller estimates (a subset of ``geometry.names``);
            the others are held at nominal, zero in ``theta_initial`` (on a tree, those
            shared with other branches that the data leave dependent,
            :func:`adaptkin.calibration.geometric_identifiability.held_shared`). Default: all.
        null_gain: ``K_n`` [1/s] of the null-space motion of a redundant task.
        true_compliance: Gravity compliances [rad/Nm] of the true arm by revolute chain
            joint (module docstring); none by default.
    """

    geometry: GeometricModel
    theta_true: np.ndarray
    task: Task
    excitation: JointExcitation | FourierExcitation
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    relinearization: RelinearizationSettings = field(default_factory=RelinearizationSettings)
    duration: float = 10.0
    rate: float = 1000.0
    noise_std: float = 0.0
    orientation_noise_std: float | None = None
    orientation_weight: float = 0.1
    seed: int = 0
    theta_initial: np.ndarray | None = None
    estimated: list[str] | None = None
    null_gain: float = 2.0
    true_compliance: dict[str, float] | None = None

    def __post_init__(self) -> None:
        self.theta_true = self.geometry.check(self.theta_true, "theta_true")
        names = self.geometry.names
        self.true_geometry  # noqa: B018  # checks the compliances: revolute joints with mass
        for joint, c in (self.true_compliance or {}).items():
            name = f"{joint}.compliance"
            if name in names and self.theta_true[names.index(name)] != c:
                raise InvalidArgument(
                    "theta_true", f"{name} is {self.theta_true[names.index(name)]!r}, but the "
                    f"true arm's compliance is {c!r} (true_compliance): give the same value"
                )  # fmt: skip
        unknown = [n for n in self.estimated or [] if n not in names]
        if unknown or (self.estimated is not None and not self.estimated):
            raise InvalidArgument(
                "estimated", f"need a non-empty subset of {', '.join(names)}; got {unknown}"
            )
        for name in ("duration", "rate"):
            if not getattr(self, name) > 0:
                raise InvalidArgument(name, f"must be > 0, got {getattr(self, name)}")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise InvalidArgument("noise_std", f"must be >= 0 m, got {self.noise_std}")
        if self.theta_initial is not None:
            self.theta_initial = self.geometry.check(self.theta_initial, "theta_initial")
            estimated = set(self.columns)
            held = [n for k, n in enumerate(names)
                    if k not in estimated and self.theta_initial[k] != 0.0]  # fmt: skip
            if held:
                raise InvalidArgument(
                    "theta_initial", "the controller's model holds the parameters it does not "
                    f"estimate at nominal; theta_initial must be 0 on them, not on {held}"
                )  # fmt: skip

    @property
    def true_geometry(self) -> GeometricModel:
        """The true arm's model: :attr:`geometry` deflected by the compliances of
        :attr:`true_compliance` it does not select (the same parameter vector; :attr:`geometry`
        itself when there are none). Built on each call (not kept: the experiment's
        ``__dict__`` is its fields)."""
        g = self.geometry
        unselected = {joint: c for joint, c in (self.true_compliance or {}).items()
                      if f"{joint}.compliance" not in g.names}  # fmt: skip
        if not unselected:
            return g
        return GeometricModel(g.robot, g.frame, g.names, g.base, g.marker, unselected)

    @property
    def columns(self) -> np.ndarray:
        """Indices (in ``geometry``'s vector) of the estimated parameters."""
        names = self.geometry.names
        chosen = set(names if self.estimated is None else self.estimated)
        return np.array([k for k, n in enumerate(names) if n in chosen], dtype=int)

    @property
    def estimated_geometry(self) -> GeometricModel:
        """The model the controller estimates (``geometry`` itself when all are estimated)."""
        if self.estimated is None:
            return self.geometry
        names = [self.geometry.names[k] for k in self.columns]
        return GeometricModel(self.geometry.robot, self.geometry.frame, names)

    @property
    def planned_theta(self) -> np.ndarray:
        """The estimate (p,) the desired path is planned through: ``theta_initial``, or the
        nominal (zero)."""
        if self.theta_initial is None:
            return np.zeros(self.geometry.size)
        return np.array(self.theta_initial, dtype=float)

    def full_theta(self, theta: np.ndarray) -> np.ndarray:
        """An estimate of :attr:`estimated_geometry` as ``geometry``'s vector (p,), the held
        parameters at nominal (zero), as the controller's model holds them."""
        out = np.zeros(self.geometry.size)
        out[self.columns] = theta
        return out

    def controller(self) -> GeometricController:
        """A fresh controller for this experiment (on :attr:`estimated_geometry`)."""
        initial = (
            None
            if self.theta_initial is None
            else np.asarray(self.theta_initial, dtype=float)[self.columns]
        )
        return GeometricController(
            self.estimated_geometry, self.task, self.settings, self.relinearization, initial,
            self.orientation_weight,
        )  # fmt: skip

    def run(
        self,
        controller: GeometricController | None = None,
        callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
    ) -> GeometricRun:
        """Simulate and return the record.

        Args:
            controller: The controller to run (default :meth:`controller`).
            callback: Called after each control step as ``callback(t, q, theta_hat)`` (time
                [s], the measured configuration (nq,), the estimate as ``geometry``'s vector
                (p,)), e.g. a live view (:class:`adaptkin.views.live.LiveView`).
        """
        ctl = controller or self.controller()
        task, geometry = self.task, self.geometry
        full = self.estimated is None
        truth = self.true_geometry.linearize(self.theta_true)
        planned = geometry.linearize(self.planned_theta)
        model = truth.model
        dt = 1.0 / self.rate
        steps = int(round(self.duration * self.rate)) + 1
        rng = np.random.default_rng(self.seed)
        sigma_R = (
            self.noise_std / self.orientation_weight
            if self.orientation_noise_std is None
            else self.orientation_noise_std
        )
        rows, v = list(task.rows), list(task.v_indices)
        orientation = any(r >= 3 for r in rows)
        redundant = task.n_joints > task.dim
        rec: dict[str, Any] = {
            "t": np.arange(steps) * dt, "q": np.empty((steps, model.nq)),
            "x": np.empty((steps, 3)), "R": np.empty((steps, 3, 3)),
            "e": np.empty((steps, task.dim)), "tau": np.empty((steps, task.n_joints)),
            "theta": np.empty((steps, geometry.size)), "sigma_min": np.empty(steps),
        }  # fmt: skip
        q = task.configuration(self.excitation.joint_sample(0.0)[0])
        velocity = np.zeros(model.nv)
        observe = getattr(self.excitation, "observe", None)
        for k in range(steps):
            t = float(rec["t"][k])
            if observe is not None:
                observe(t, ctl)
            measured = truth.evaluate(q)
            x = measured.x + (rng.normal(0.0, self.noise_std, 3) if self.noise_std else 0.0)
            R = measured.R
            if sigma_R > 0:
                R = pin.exp3(rng.normal(0.0, sigma_R, 3)) @ R
            q_exc, qdot_exc = self.excitation.joint_sample(t)
            desired = planned.evaluate(task.configuration(q_exc))
            xd = np.array([desired.x[r] if r < 3 else 0.0 for r in rows])
            xd_dot = desired.J[rows][:, v] @ qdot_exc
            z = (
                null_space_reference(task.active(q), q_exc, qdot_exc, self.null_gain)
                if redundant
                else None
            )
            if orientation:
                tau = ctl.step(t, q, x, xd, xd_dot, R, desired.R, z)
            else:
                tau = ctl.step(t, q, x, xd, xd_dot, None, None, z)
            rec["q"][k], rec["x"][k], rec["R"][k] = q, x, R
            rec["e"][k], rec["tau"][k] = ctl.last_error, tau
            rec["theta"][k] = ctl.phi_hat if full else self.full_theta(ctl.phi_hat)
            rec["sigma_min"][k] = ctl.last_sigma_min
            if callback is not None:
                callback(t, q, rec["theta"][k])
            velocity[v] = tau
            q = pin.integrate(model, q, velocity * dt)
        return GeometricRun(
            theta_true=self.theta_true.copy(), names=list(geometry.names),
            relinearizations=ctl.relinearizations, **rec,
        )  # fmt: skip
