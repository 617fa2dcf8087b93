r"""Any URDF arm: load by name or path, draw a true arm, build and run an identification.

:func:`arm_experiment` builds the experiment of ``adaptkin simulate --robot NAME`` (the whole
command, run and outputs included, is :func:`adaptkin.arms.pipeline.simulate_arm`):

1. the nominal robot (catalogue name or URDF + package dirs) and a square task;
2. the selection ``phi`` (default: every joint-origin translation on the chain to the frame,
   :func:`adaptkin.calibration.identifiability.chain_parameter_names`);
3. the identifiability analysis over the active joints' range; only the base parameters are
   estimated, the others stay at nominal (:mod:`adaptkin.calibration.identifiability`);
4. the true arm: a given URDF, or the nominal one with every selected parameter perturbed,
   ``selection_true = phi_0 + sigma * N(0, I)`` (seeded);
5. a reachable excitation (:func:`adaptkin.arms.excitation.reachable_excitation`) and the
   experiment, with absolute-position points in the stack.

After :meth:`ArmSetup.run`, :meth:`ArmSetup.calibrated_robot` and
:meth:`ArmSetup.write_calibrated_urdf` (given the run) give the identified geometry. The one
export of an estimate is :func:`export_urdf` (nominal robot, parameters, estimate): the methods of
:class:`ArmSetup` and :class:`adaptkin.arms.pipeline.ArmSimulation` call it, and it calls
:func:`adaptkin.calibration.urdf_export.write_calibrated_urdf`, the file-level writer (a URDF and
joint origins), which every other export also goes through.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from adaptkin.arms.default_task import default_task
from adaptkin.arms.excitation import ARM_FREQUENCIES
from adaptkin.arms.excitations import build_excitation
from adaptkin.calibration.identifiability import (
    IdentifiabilityReport,
    analyse,
    chain_parameter_names,
)
from adaptkin.calibration.urdf_export import export_urdf, export_urdf_bytes
from adaptkin.calibration.validation import ValidationReport, validate_against_truth
from adaptkin.control.controller import ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.starts import check_task_rank, choose_start
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.trajectories import Trajectory

__all__ = [
    "ARM_SETTINGS",
    "ARM_STACK_SETTINGS",
    "ArmSetup",
    "arm_experiment",
    "chain_joints",
    "default_frame",
    "default_joints",
    "export_urdf",
    "export_urdf_bytes",
    "load_robot",
    "perturbed_robot",
    "validate_setup",
]

#: The paper's estimator on arms: its gains and history stack (N = 30, a window and an absolute
#: point offered every 10 ms, singular-value maximisation). It keeps N points chosen for
#: conditioning, so with noise it stays well above the statistical limit (docs/performance.md).
ARM_STACK_SETTINGS = ControllerSettings.for_arms("stack")

#: Default settings for calibrating arms: the paper's gains and update law (11), with the
#: information sum in place of the stack (every sample's window and absolute point summed into
#: ``S`` and ``b``, none forgotten), which reaches the batch least-squares accuracy with noise.
#: The sum never forgets, so one bad sample would stay in it for good: the outlier gate is on
#: (ratio 5, :class:`adaptkin.estimation.robust.ResidualGate`); it screens tracker and encoder
#: glitches alike. ``ControllerSettings.for_arms()``.
ARM_SETTINGS = ControllerSettings.for_arms()


def load_robot(
    name: str | None = None,
    urdf: str | Path | None = None,
    package_dirs: Sequence[str | Path] = (),
) -> Robot:
    """A robot from the catalogue (``name``) or from a URDF file (``urdf``).

    Raises:
        InvalidArgument: Neither or both given.
        RobotNotFound: Unknown catalogue name (lists the valid ones).
        URDFError: The file cannot be read.
    """
    if name is None and urdf is None:
        raise InvalidArgument(
            "robot", "give a catalogue name (--robot, see `adaptkin robots`) or a URDF (--urdf)"
        )
    if name is not None and urdf is not None:
        raise InvalidArgument("robot", "give either a catalogue name or a URDF path, not both")
    if name is not None:
        return Robot.from_catalogue(name, package_dirs)
    return Robot.from_urdf(urdf, package_dirs)  # type: ignore[arg-type]


def default_frame(robot: Robot) -> str:
    """The catalogue's default end-effector frame, else the last link of the model."""
    from adaptkin.arms.catalogue import get_robot, robot_names

    if robot.name in robot_names():
        return get_robot(robot.name).default_frame
    return robot.link_names[-1]


def chain_joints(robot: Robot, frame: str) -> list[str]:
    """Moving one-DoF joints from the root to ``frame``, base first; a joint of the chain that
    mimics another (URDF ``<mimic>``) stands for its master."""
    model = robot.model
    parent = int(model.frames[robot.frame_id(frame)].parentJoint)
    valid = set(robot.one_dof_joint_names)
    mimic = robot.mimic
    names: list[str] = []
    for j in model.supports[parent][1:]:
        name = model.names[int(j)]
        name = mimic[name].master if name in mimic else name
        if name in valid and name not in names:
            names.append(name)
    return names


def default_joints(robot: Robot, frame: str, axes: Sequence[str]) -> list[str]:
    """The chain's joints when they are as many as the axes, else the best-conditioned subset
    of the chain (:func:`adaptkin.arms.default_task.default_task`).

    Raises:
        InvalidTask: The chain has fewer joints than the task has axes (the message names axes
            that would work).
    """
    return list(default_task(robot, frame, axes).joints)


def perturbed_robot(
    nominal: Robot, parameters: ParameterSet, sigma: float, seed: int
) -> tuple[Robot, np.ndarray]:
    """A true arm with every selected parameter perturbed: ``phi_0 + sigma * N(0, I)`` [m].

    Returns:
        ``(robot, phi_true)``.

    Raises:
        InvalidArgument: ``sigma`` negative or not finite.
    """
    if not np.isfinite(sigma) or sigma < 0:
        raise InvalidArgument("sigma", f"must be >= 0 m, got {sigma}")
    rng = np.random.default_rng(seed)
    phi_true = parameters.nominal + sigma * rng.standard_normal(len(parameters))
    return parameters.apply(nominal, phi_true), phi_true


@dataclass
class ArmSetup:
    """An identification experiment on an arm, with what is needed to interpret it.

    Attributes:
        nominal: Nominal robot.
        true_robot: The simulated true arm.
        selection: All selected parameters (on ``nominal``).
        report: Identifiability of ``selection`` for the task.
        parameters: The estimated base parameters (``report.base_parameters``).
        selection_true: True values of the whole selection (``len(selection)``,) [m]. Not what
            the run's ``RunResult.phi_true`` holds: that is :attr:`beta_true`, the true values
            of the estimated base parameters (their identifiable combinations).
        experiment: The experiment (estimates ``parameters``; ``phi_reference`` is the true
            identifiable combinations).
        trajectory: The desired trajectory.
        perturbed: Whether the true arm was drawn by perturbing the nominal one (then
            :meth:`write_true_urdf` reproduces it exactly); False when it was given.
        task_note: What was chosen by default for the task's axes or joints (one line, empty
            when both were given; :class:`adaptkin.arms.default_task.DefaultTask`).
        warnings: What the user should know before trusting the run (e.g. combinations that
            the estimator cannot learn with window integrals only); printed by ``simulate`` and
            written into ``identifiability.json``.
    """

    nominal: Robot
    true_robot: Robot
    selection: ParameterSet
    report: IdentifiabilityReport
    parameters: ParameterSet
    selection_true: np.ndarray
    experiment: Experiment
    trajectory: Trajectory
    perturbed: bool = True
    task_note: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def task(self) -> Task:
        return self.experiment.task

    @property
    def beta_true(self) -> np.ndarray:
        """True identifiable combinations (rank,) [m]."""
        return self.report.base_values(self.selection_true, self.selection.nominal)

    @property
    def phi_true(self) -> np.ndarray:
        """Deprecated name of :attr:`selection_true` (the whole selection's true values, not
        ``RunResult.phi_true``, which is :attr:`beta_true`)."""
        warnings.warn(
            "ArmSetup.phi_true is deprecated: use selection_true (every selected parameter) or "
            "beta_true (the estimated base parameters, what RunResult.phi_true holds)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.selection_true

    def run(self, progress=None) -> RunResult:  # type: ignore[no-untyped-def]
        """Run the experiment."""
        return self.experiment.run(progress)

    def calibrated_robot(self, beta: np.ndarray) -> Robot:
        """The nominal robot with the estimate ``beta`` on the base parameters."""
        return self.parameters.apply(self.nominal, beta)

    def write_calibrated_urdf(self, beta: np.ndarray | RunResult, destination: str | Path) -> Path:
        """Write the calibrated URDF: the nominal file with the base parameters' origins
        replaced (other components of those origins and everything else kept); :func:`export_urdf`
        on this setup.

        Args:
            beta: The estimate of the base parameters (p,) [m], or the run itself
                (``setup.write_calibrated_urdf(setup.run(), "calibrated.urdf")``: its final
                estimate).
            destination: The file to write.
        """
        if isinstance(beta, RunResult):
            beta = beta.phi_final
        return export_urdf(self.nominal, self.parameters, beta, destination)

    def write_true_urdf(self, destination: str | Path) -> Path:
        """Write the true arm as a URDF (the nominal file with every selected origin changed)."""
        return export_urdf(self.nominal, self.selection, self.selection_true, destination)

    def calibrated_urdf(self, beta: np.ndarray) -> bytes:
        """The content :meth:`write_calibrated_urdf` writes."""
        return export_urdf_bytes(self.nominal, self.parameters, beta)

    def true_urdf(self) -> bytes:
        """The content :meth:`write_true_urdf` writes."""
        return export_urdf_bytes(self.nominal, self.selection, self.selection_true)


def arm_experiment(
    nominal: Robot,
    frame: str | None = None,
    axes: str | Sequence[str] | None = None,
    joints: str | Sequence[str] | None = None,
    params: str | Sequence[str] | None = None,
    true_robot: Robot | None = None,
    perturb: float = 0.005,
    seed: int = 0,
    duration: float = 10.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    settings: ControllerSettings = ARM_SETTINGS,
    q0: Sequence[float] | np.ndarray | None = None,
    trajectory: Trajectory | None = None,
    samples: int = 200,
    amplitude: float = 0.6,
    frequencies: Sequence[float] = ARM_FREQUENCIES,
    excitation: str = "default",
) -> ArmSetup:
    """Build an identification experiment on any arm.

    Args:
        nominal: Nominal robot (e.g. from :func:`load_robot`).
        frame: Task frame; default :func:`default_frame`.
        axes: Task axes, e.g. ``"x,y,z"`` or ``"x,y,z,rx,ry,rz"``; default: the chain's
            (:func:`adaptkin.arms.default_task.default_task`: the pose on 6-joint chains, the
            position on 3 chosen joints of longer or shorter ones).
        joints: Active joints, as many as axes, or more (a redundant task: the damped
            pseudo-inverse law with the null space following the excitation's joints,
            :class:`adaptkin.sim.experiment.Experiment`); default: the chain if it has as many
            as the axes, else its best-conditioned subset.
        params: Parameter names or patterns (a list, or one comma-separated string); default:
            every origin translation on the chain.
        true_robot: The true arm; default: ``nominal`` perturbed by ``perturb`` [m] (seeded).
        perturb: Standard deviation of the perturbation of every selected parameter [m].
        seed: Seed of the perturbation, the start and the excitation.
        duration, rate, noise_std: As :class:`adaptkin.sim.experiment.Experiment`.
        settings: Controller settings; the bounds are set around the nominal values if None.
        q0: Start of the active joints (n,) [rad]; default :func:`choose_start`.
        trajectory: Desired trajectory; default: the ``excitation``.
        samples: Configurations of the identifiability analysis.
        amplitude: Peak joint excursion [rad] of the default excitation
            (:func:`~adaptkin.arms.excitation.reachable_excitation`).
        frequencies: Its base frequencies [Hz].
        excitation: ``default`` (:func:`~adaptkin.arms.excitation.reachable_excitation`),
            ``designed`` or ``active`` (:func:`adaptkin.arms.excitations.build_excitation`),
            when no ``trajectory`` is given.

    Raises:
        NotIdentifiable: Nothing selected can be identified with this task.
        InvalidTask: The task's Jacobian is singular at every configuration
            (:func:`adaptkin.model.starts.check_task_rank`).
        InvalidTask, FrameNotFound, JointNotFound, ParameterNotFound: Bad task or selection.
    """
    frame = default_frame(nominal) if frame is None else frame
    chosen = default_task(nominal, frame, axes, joints)
    parsed_axes, joint_names = chosen.axes, chosen.joints
    names = chain_parameter_names(nominal, frame) if params is None else params
    selection = ParameterSet(nominal, names)
    # more joints than axes: a redundant task, run by the pseudo-inverse law with a null space
    square = len(joint_names) <= len(parsed_axes)
    task = Task.create(nominal, frame, parsed_axes, joint_names, square=square)
    report = analyse(nominal, selection, task, samples=samples, seed=seed)
    parameters = ParameterSet(nominal, report.base_parameters)
    check_task_rank(nominal, parameters, task, seed=seed)
    start = (
        choose_start(nominal, parameters, task, seed=seed)
        if q0 is None
        else np.asarray(q0, dtype=float)
    )
    task = Task.create(
        nominal, frame, parsed_axes, joint_names, task.configuration(start), square=square
    )
    perturbed = true_robot is None
    if true_robot is None:
        true_robot, phi_true = perturbed_robot(nominal, selection, perturb, seed)
    else:
        phi_true = selection.read(true_robot.model)
    if trajectory is None:
        trajectory = build_excitation(
            excitation,
            nominal,
            parameters,
            task,
            start,
            duration,
            seed=seed,
            rate=rate,
            amplitude=amplitude,
            frequencies=frequencies,
        )
    beta_true = report.base_values(phi_true, selection.nominal)
    experiment = Experiment(
        nominal,
        true_robot,
        parameters,
        task,
        trajectory,
        settings,
        q0=start,
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        seed=seed,
        phi_reference=beta_true,
    )
    return ArmSetup(
        nominal,
        true_robot,
        selection,
        report,
        parameters,
        phi_true,
        experiment,
        trajectory,
        perturbed,
        chosen.note,
    )


def validate_setup(
    setup: ArmSetup, beta_hat: np.ndarray, samples: int = 200, seed: int = 0
) -> ValidationReport:
    """Validation report (:mod:`adaptkin.calibration.validation`) of an estimate from an arm
    experiment."""
    return validate_against_truth(
        setup.nominal,
        setup.calibrated_robot(beta_hat),
        setup.true_robot,
        setup.task,
        setup.parameters.names,
        beta_hat,
        setup.beta_true,
        samples=samples,
        seed=seed,
    )
