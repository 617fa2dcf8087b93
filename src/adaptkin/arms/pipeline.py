r"""The simulate pipeline: identifiability, run, calibrated URDF, validation against the truth.

:func:`simulate_arm` is what ``adaptkin simulate`` computes, as one call:

1. :func:`prepare_simulation`: the controller settings (:data:`~adaptkin.arms.setup.ARM_SETTINGS`,
   the information sum, or :data:`~adaptkin.arms.setup.ARM_STACK_SETTINGS`, the paper's history
   stack; optionally without absolute-position points, as in the paper) and
   :func:`~adaptkin.arms.setup.arm_experiment` (identifiability analysis, true arm, start,
   excitation), then projection bounds ``[lo, hi]`` [m] on every estimated parameter if given;
2. :func:`run_simulation`: the run, the calibrated URDF (the nominal file with the final
   estimate ``beta = phihat(T)`` [m] on the base parameters' origins), the true arm's URDF when it
   was drawn by perturbing the nominal one, and the validation of ``beta`` against the true arm
   on held-out configurations (:func:`~adaptkin.arms.setup.validate_setup`, seeded with the run's
   seed).

:class:`ArmSimulation` holds every output and :meth:`ArmSimulation.write` writes the files of the
command: ``run.npz``, ``summary.json``, ``identifiability.json``, ``calibrated.urdf``,
``true.urdf`` (perturbed truth only) and ``validation.json``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.arms.setup import (
    ARM_SETTINGS,
    ARM_STACK_SETTINGS,
    ArmSetup,
    arm_experiment,
    validate_setup,
)
from adaptkin.calibration.identifiability import IdentifiabilityReport
from adaptkin.calibration.joint_ranges import limit_excursions
from adaptkin.calibration.validation import ValidationReport
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.branches import BranchMotion, off_branch_motion
from adaptkin.model.robot import Robot
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.trajectories import Trajectory

__all__ = [
    "INFORMATION_SETTINGS",
    "ArmSimulation",
    "prepare_simulation",
    "run_simulation",
    "simulate_arm",
]

#: Estimators of :func:`prepare_simulation`: ``information`` -> settings.
INFORMATION_SETTINGS = {"sum": ARM_SETTINGS, "stack": ARM_STACK_SETTINGS}


@dataclass(frozen=True)
class ArmSimulation:
    """Everything a simulated identification of an arm produces (what ``adaptkin simulate``
    writes).

    Attributes:
        setup: The arm setup: nominal and true arms, selection, identifiability report, experiment.
        result: The run (``run.npz``).
        validation: Position errors of the nominal and calibrated models against the true arm on
            held-out configurations [mm], and the error of each identified combination [m]
            (``validation.json``).
        calibrated_urdf: Content of ``calibrated.urdf``: the nominal URDF with the final estimate
            on the base parameters' origins (bytes, in the nominal file's encoding).
        true_urdf: Content of ``true.urdf`` when the true arm was drawn by perturbing the nominal
            one; None when it was given.
        off_branch: End links off the measured branch that the calibrated model moves
            (:func:`adaptkin.model.branches.off_branch_motion`; ``validation.json``,
            ``"off_branch"``): empty unless a parameter shared with other branches of a tree is
            estimated.
    """

    setup: ArmSetup
    result: RunResult
    validation: ValidationReport
    calibrated_urdf: bytes
    true_urdf: bytes | None
    off_branch: list[BranchMotion] = field(default_factory=list)

    @property
    def identifiability(self) -> IdentifiabilityReport:
        """The identifiability analysis of the selection (``identifiability.json``)."""
        return self.setup.report

    @property
    def summary(self) -> dict[str, Any]:
        """The run's summary (``summary.json``, :meth:`RunResult.summary`) and the joints the
        run moved outside their URDF limits (``joint_limits_exceeded``,
        :func:`adaptkin.calibration.joint_ranges.limit_excursions`)."""
        excursions = limit_excursions(self.setup.nominal, self.result.q)
        return {**self.result.summary(), "joint_limits_exceeded": excursions}

    def write_calibrated_urdf(self, destination: str | Path) -> Path:
        """Write :attr:`calibrated_urdf` (the nominal URDF with the final estimate) to a file;
        the same bytes as ``setup.write_calibrated_urdf(result, destination)``."""
        path = Path(destination)
        path.write_bytes(self.calibrated_urdf)
        return path

    def write(self, out: str | Path) -> list[str]:
        """Write the command's files into the folder ``out`` (created if needed).

        Returns:
            The names written, in order: ``run.npz``, ``summary.json``, ``identifiability.json``,
            ``calibrated.urdf``, ``true.urdf`` (if any), ``validation.json``.
        """
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.result.save(out / "run.npz")
        files: dict[str, str | bytes] = {
            "summary.json": json.dumps(self.summary, indent=2),
            "identifiability.json": json.dumps(
                {**self.identifiability.to_dict(), "warnings": self.setup.warnings}, indent=2
            ),
            "calibrated.urdf": self.calibrated_urdf,
        }
        if self.true_urdf is not None:
            files["true.urdf"] = self.true_urdf
        validation = self.validation.to_dict()
        validation["off_branch"] = [m.to_dict() for m in self.off_branch]
        files["validation.json"] = json.dumps(validation, indent=2)
        for name, content in files.items():
            if isinstance(content, bytes):
                (out / name).write_bytes(content)
            else:
                (out / name).write_text(content)
        return ["run.npz", *files]


def prepare_simulation(
    nominal: Robot,
    frame: str | None = None,
    axes: str | Sequence[str] | None = None,
    joints: str | Sequence[str] | None = None,
    params: str | Sequence[str] | None = None,
    true_robot: Robot | None = None,
    perturb: float = 0.005,
    information: str = "sum",
    paper_stack: bool = False,
    trajectory: Trajectory | None = None,
    q0: Sequence[float] | np.ndarray | None = None,
    bounds: tuple[float, float] | None = None,
    duration: float = 20.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    seed: int = 0,
    window: float | None = None,
    record_rate: float | None = None,
    excitation: str = "default",
) -> ArmSetup:
    """Build the experiment of :func:`simulate_arm` without running it.

    Args:
        nominal: Nominal robot (e.g. :func:`adaptkin.arms.setup.load_robot`).
        frame: Task frame; default: the robot's default end-effector frame.
        axes: Task axes, e.g. ``"x,y,z"`` or ``"x,y,z,rx,ry,rz"``; default: the chain's
            (:func:`adaptkin.arms.default_task.default_task`).
        joints: Active joints, as many as axes; default: the chain if it has that many, else
            its best-conditioned subset.
        params: Parameter names or glob patterns; default: every origin translation on the chain.
        true_robot: The true arm; default: ``nominal`` with every selected parameter perturbed by
            ``perturb`` [m] (seeded).
        perturb: Standard deviation of that perturbation [m].
        information: ``"sum"``: every sample's window and absolute point summed into the learning
            term (:data:`~adaptkin.arms.setup.ARM_SETTINGS`); ``"stack"``: the paper's history
            stack of 30 points (:data:`~adaptkin.arms.setup.ARM_STACK_SETTINGS`).
        paper_stack: Window integrals only, no absolute-position points (the paper).
        trajectory: Desired trajectory; default: a reachable joint excitation.
        q0: Start of the active joints (n,) [rad]; default: chosen by the setup.
        bounds: ``(lo, hi)`` [m], projection bounds of every estimated parameter; default: the
            settings' (initial +- 0.2 m).
        duration: Run length [s].
        rate: Control rate [Hz].
        noise_std: Position measurement noise, standard deviation per axis [m].
        seed: Seed of the perturbation, start, excitation, noise and held-out configurations.
        window: Window ``dt_w`` [s] of eqs. (12)-(13); default the settings' (0.01 s). Either
            is lengthened to two control periods at low rates
            (:attr:`adaptkin.sim.experiment.Experiment.effective_settings`).
        record_rate: Rate [Hz] of the recorded samples; default: every step up to 100 001
            samples (:attr:`adaptkin.sim.experiment.Experiment.record_stride`).
        excitation: ``default``, ``designed`` or ``active`` (when no ``trajectory`` is given;
            :func:`adaptkin.arms.excitations.build_excitation`).

    Raises:
        InvalidArgument: Unknown ``information``.
        NotIdentifiable: Nothing selected can be identified with this task, or (``paper_stack``)
            nothing that window integrals see.
        InvalidTask, FrameNotFound, JointNotFound, ParameterNotFound: Bad task or selection.
    """
    if information not in INFORMATION_SETTINGS:
        raise InvalidArgument("information", f"must be 'sum' or 'stack', got {information!r}")
    settings = INFORMATION_SETTINGS[information]
    if paper_stack:
        settings = replace(settings, absolute_points=False)
    if window is not None:
        settings = replace(settings, window=window)
    setup = arm_experiment(
        nominal,
        frame=frame,
        axes=axes,
        joints=joints,
        params=params,
        true_robot=true_robot,
        perturb=perturb,
        seed=seed,
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        settings=settings,
        q0=q0,
        trajectory=trajectory,
        excitation=excitation,
    )
    if paper_stack:
        _check_window_information(setup)
    if bounds is not None:
        p = len(setup.parameters)
        setup.experiment.settings = replace(
            settings, bounds=(np.full(p, bounds[0]), np.full(p, bounds[1]))
        )
    if record_rate is not None:
        setup.experiment = replace(setup.experiment, record_rate=record_rate)
    return setup


def _check_window_information(setup: ArmSetup) -> None:
    """With window integrals only (``paper_stack``), what the windows see is all that is learned:
    refuse a selection they see nothing of, warn when they see only part of it.

    Raises:
        NotIdentifiable: Window differences determine none of the estimated combinations
            (constant offsets, e.g. the first joint's origin: seen only in absolute positions).
    """
    report = setup.report
    if report.rank_differences == 0:
        raise NotIdentifiable(
            f"with --paper-stack (window integrals only) nothing can be learned: the "
            f"{report.rank} identifiable combinations are constant offsets of {report.frame!r} "
            "that position differences do not see",
            report.base_parameters,
            hint="drop --paper-stack (absolute-position points see offsets), or select "
            "parameters that the active joints rotate",
        )
    if report.rank_differences < report.rank:
        setup.warnings.append(
            f"with --paper-stack (window integrals only) only {report.rank_differences} of the "
            f"{report.rank} identifiable combinations can be learned; the other "
            f"{report.rank - report.rank_differences} (constant offsets) stay at their initial "
            "values: drop --paper-stack to learn them from absolute positions"
        )


def run_simulation(
    setup: ArmSetup,
    progress: Callable[[float], None] | None = None,
    callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
) -> ArmSimulation:
    """Run a prepared setup and derive the calibrated URDF and the validation.

    Args:
        setup: From :func:`prepare_simulation` (or :func:`~adaptkin.arms.setup.arm_experiment`).
        progress: Called with the fraction done (0..1), as :meth:`Experiment.run`.
        callback: Called every control step with ``(t, q, phi_hat)`` (e.g. a live view).
    """
    result = setup.experiment.run(progress=progress, callback=callback)
    beta = result.phi_final
    return ArmSimulation(
        setup=setup,
        result=result,
        validation=validate_setup(setup, beta, seed=setup.experiment.seed),
        calibrated_urdf=setup.calibrated_urdf(beta),
        true_urdf=setup.true_urdf() if setup.perturbed else None,
        off_branch=off_branch_motion(
            setup.nominal,
            setup.calibrated_robot(beta),
            setup.task.frame,
            seed=setup.experiment.seed,
        ),
    )


def simulate_arm(
    nominal: Robot,
    frame: str | None = None,
    axes: str | Sequence[str] | None = None,
    joints: str | Sequence[str] | None = None,
    params: str | Sequence[str] | None = None,
    true_robot: Robot | None = None,
    perturb: float = 0.005,
    information: str = "sum",
    paper_stack: bool = False,
    trajectory: Trajectory | None = None,
    q0: Sequence[float] | np.ndarray | None = None,
    bounds: tuple[float, float] | None = None,
    duration: float = 20.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
    window: float | None = None,
    record_rate: float | None = None,
    excitation: str = "default",
) -> ArmSimulation:
    """Simulate the identification of an arm: ``adaptkin simulate`` as a function.

    The arguments are those of :func:`prepare_simulation` (defaults as the command's) and of
    :func:`run_simulation`; ``simulate_arm(load_robot("ur5"))`` gives what
    ``adaptkin simulate --robot ur5`` writes (the default task of the 6-joint UR5: its pose)
    (:meth:`ArmSimulation.write`).

    Raises:
        InvalidArgument: Unknown ``information``, bad bounds or start.
        NotIdentifiable: Nothing selected can be identified with this task.
        InvalidTask, FrameNotFound, JointNotFound, ParameterNotFound: Bad task or selection.
    """
    setup = prepare_simulation(
        nominal,
        frame=frame,
        axes=axes,
        joints=joints,
        params=params,
        true_robot=true_robot,
        perturb=perturb,
        information=information,
        paper_stack=paper_stack,
        trajectory=trajectory,
        q0=q0,
        bounds=bounds,
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        seed=seed,
        window=window,
        record_rate=record_rate,
        excitation=excitation,
    )
    return run_simulation(setup, progress, callback)
