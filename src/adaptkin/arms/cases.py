r"""Named identification cases: the benchmark's and the accuracy study's arms, ready to build.

A case is a robot of the catalogue with a task frame, task axes and active joints (:data:`CASES`)
and the controller settings it runs with (:data:`CASE_SETTINGS`). ``paper_2link`` is the paper's
preset (:func:`adaptkin.sim.presets.paper_experiment`); every other case is an arm built by
:func:`adaptkin.arms.setup.arm_experiment` with its defaults: every joint-origin translation on
the chain selected, the base parameters estimated, a true arm perturbed by 5 mm per parameter
(seeded), a reachable joint excitation. Durations in [s], rates in [Hz], noise in [m].
"""

from __future__ import annotations

from dataclasses import dataclass

from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import (
    ARM_SETTINGS,
    ARM_STACK_SETTINGS,
    ArmSetup,
    arm_experiment,
    load_robot,
)
from adaptkin.control.controller import ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.geometric_experiment import GeometricExperiment
from adaptkin.sim.presets import paper_experiment

__all__ = [
    "CASES",
    "CASE_SETTINGS",
    "COMPLIANT_CASES",
    "GEOMETRIC_CASES",
    "BenchCase",
    "arm_setup",
    "build_case",
]

#: Cases: name -> (robot, frame, axes, active joints). ``paper_2link`` is the preset;
#: the arms are built by :func:`adaptkin.arms.setup.arm_experiment` (its defaults otherwise).
CASES: dict[str, tuple[str, str, str, str | None]] = {
    "paper_2link": ("planar_2link", "ee_link", "x,y", "joint1,joint2"),
    "ur5_pose6": ("ur5", "tool0", "x,y,z,rx,ry,rz", None),
    # joints 2, 4 and 6 are parallel while 3 and 5 are locked at 0: that task is singular
    "panda_pos3": ("panda", "panda_hand", "x,y,z", "panda_joint1,panda_joint2,panda_joint4"),
    "ur5_pose6_stack": ("ur5", "tool0", "x,y,z,rx,ry,rz", None),
    "panda_pos3_stack": (
        "panda",
        "panda_hand",
        "x,y,z",
        "panda_joint1,panda_joint2,panda_joint4",
    ),
    # the full geometric model, online (adaptkin.arms.geometric_setup)
    "ur5_full": ("ur5", "tool0", "x,y,z,rx,ry,rz", None),
    # the same with gravity compliances, a true arm that yields, estimated online
    "ur5_full_compliance": ("ur5", "tool0", "x,y,z,rx,ry,rz", None),
}
#: Cases of the full geometric model: name -> preset.
GEOMETRIC_CASES: dict[str, str] = {"ur5_full": "full", "ur5_full_compliance": "full"}
#: Full-model cases with gravity compliances: name -> the true arm's [rad/Nm] (stiffnesses of
#: 2500, 4000 and 10 000 Nm/rad), every revolute joint's compliance estimated online.
COMPLIANT_CASES: dict[str, dict[str, float]] = {
    "ur5_full_compliance": {
        "shoulder_lift_joint": -4e-4,
        "elbow_joint": -2.5e-4,
        "wrist_1_joint": -1e-4,
    },
}

#: Settings per arm case, by name: the default for arms (:data:`adaptkin.arms.setup.ARM_SETTINGS`,
#: the information sum fed every sample, which reaches the batch accuracy, docs/performance.md),
#: or for the ``_stack`` cases the paper's history stack
#: (:data:`adaptkin.arms.setup.ARM_STACK_SETTINGS`).
CASE_SETTINGS: dict[str, str] = {
    "ur5_pose6": "ARM_SETTINGS",
    "panda_pos3": "ARM_SETTINGS",
    "ur5_pose6_stack": "ARM_STACK_SETTINGS",
    "panda_pos3_stack": "ARM_STACK_SETTINGS",
}

#: The settings the names of :data:`CASE_SETTINGS` stand for.
_SETTINGS = {"ARM_SETTINGS": ARM_SETTINGS, "ARM_STACK_SETTINGS": ARM_STACK_SETTINGS}


@dataclass(frozen=True)
class BenchCase:
    """A case: its name, a one-line description and the experiment it runs."""

    name: str
    description: str
    experiment: Experiment | GeometricExperiment


def arm_setup(
    name: str,
    settings: ControllerSettings | None = None,
    duration: float = 20.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    seed: int = 0,
    excitation: str = "default",
) -> ArmSetup:
    """The :class:`~adaptkin.arms.setup.ArmSetup` of arm case ``name`` of :data:`CASES`:
    :func:`adaptkin.arms.setup.arm_experiment` with its defaults (every joint-origin translation on
    the chain selected, the base parameters estimated, a true arm perturbed by 5 mm per
    parameter, seeded, a reachable joint excitation) and ``settings`` (default: the case's,
    :data:`CASE_SETTINGS`).

    Args:
        name: An arm case (every case of :data:`CASES` but ``paper_2link``).
        settings: Controller settings instead of the case's.
        duration: Run length [s].
        rate: Control rate [Hz].
        noise_std: Position measurement noise [m].
        seed: Seed of the true arm, the start, the excitation and the noise.
        excitation: ``default``, ``designed`` or ``active``
            (:func:`adaptkin.arms.excitations.build_excitation`).

    Raises:
        InvalidArgument: ``name`` is not an arm case (lists the valid ones).
    """
    if name not in CASE_SETTINGS:
        raise InvalidArgument(
            "case", f"unknown arm case {name!r}; valid: {', '.join(CASE_SETTINGS)}"
        )
    robot_name, frame, axes, joints = CASES[name]
    return arm_experiment(
        load_robot(robot_name),
        frame=frame,
        axes=axes,
        joints=joints,
        seed=seed,
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        settings=_SETTINGS[CASE_SETTINGS[name]] if settings is None else settings,
        excitation=excitation,
    )


def build_case(
    name: str, duration: float = 20.0, rate: float = 1000.0, noise_std: float = 0.0, seed: int = 0
) -> BenchCase:
    """Build one of :data:`CASES` as an experiment.

    ``paper_2link`` is :func:`adaptkin.sim.presets.paper_experiment`; the arms are
    :func:`arm_setup` with the settings of :data:`CASE_SETTINGS`.

    Raises:
        InvalidArgument: Unknown case (lists the valid ones).
    """
    if name not in CASES:
        raise InvalidArgument("case", f"unknown case {name!r}; valid: {', '.join(CASES)}")
    if name == "paper_2link":
        experiment = paper_experiment(duration=duration, rate=rate, noise_std=noise_std, seed=seed)
        return BenchCase(name, "paper Sec. V: planar 2-link, x,y, 2 lengths", experiment)
    if name in GEOMETRIC_CASES:
        robot_name, frame, axes, joints = CASES[name]
        geometric = geometric_arm_experiment(
            load_robot(robot_name), frame, axes, joints, GEOMETRIC_CASES[name], seed=seed,
            duration=duration, rate=rate, noise_std=noise_std,
            true_compliance=COMPLIANT_CASES.get(name), compliance=name in COMPLIANT_CASES,
        )  # fmt: skip
        description = (
            f"{robot_name}: {frame}, {axes}, {GEOMETRIC_CASES[name]} model "
            + ("with gravity compliances " if name in COMPLIANT_CASES else "")
            + f"({geometric.geometry.size} parameters, {len(geometric.columns)} estimated), "
            "re-linearised online"
        )
        return BenchCase(name, description, geometric)
    setup = arm_setup(name, None, duration, rate, noise_std, seed)
    task, settings = setup.task, setup.experiment.settings
    description = (
        f"{CASES[name][0]}: {task.frame}, {','.join(task.axes)}, {task.n_joints} joints, "
        f"{len(setup.parameters)} base params of {len(setup.selection)}"
        + f", {settings.information} ({CASE_SETTINGS[name]})"
    )
    return BenchCase(name, description, setup.experiment)
