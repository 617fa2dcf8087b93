"""The paper's experiment (Sec. V) as a preset, built through the generic machinery.

True arm: ``robots/planar_2link.urdf`` (L1 = ``joint2.x`` = 0.6 m, L2 = ``ee_joint.x`` = 0.4 m).
Nominal model / initial estimate: the same URDF with ``phi = [0.2, 0.2]`` m. ``q(0) = [-0.5, 0.5]``
rad, ``K_e = 1.5 I``, ``Gamma = 0.5 I``, ``k_cl = 1e4``, ``N = 20``, the paper's circle.
Choices the paper leaves open: window 0.01 s, a window offered to the stack every 0.01 s, bounds
``[0.05, 1.5]`` m on both lengths, 1 kHz control.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from adaptkin.control.controller import ControllerSettings
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.trajectories import PaperCircle

PAPER_PARAMS = ("joint2.x", "ee_joint.x")
PAPER_INITIAL = (0.2, 0.2)
PAPER_Q0 = (-0.5, 0.5)
PAPER_SETTINGS = ControllerSettings(
    control_gain=1.5,
    adaptation_gain=0.5,
    learning_gain=1e4,
    stack_size=20,
    window=0.01,
    record_interval=0.01,
    bounds=((0.05, 0.05), (1.5, 1.5)),
)


def robot_path(name: str) -> Path:
    """Path of a URDF shipped with adaptkin (``robots/<name>.urdf``)."""
    packaged = resources.files("adaptkin") / "robots" / f"{name}.urdf"
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[3] / "robots" / f"{name}.urdf"


def paper_experiment(
    duration: float = 20.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    seed: int = 0,
    settings: ControllerSettings | None = None,
) -> Experiment:
    """The paper's simulation (Sec. V) as an :class:`Experiment`."""
    true_robot = Robot.from_urdf(robot_path("planar_2link"))
    truth = ParameterSet(true_robot, PAPER_PARAMS)
    nominal = truth.apply(true_robot, PAPER_INITIAL)
    parameters = ParameterSet(nominal, PAPER_PARAMS)
    task = Task.create(nominal, "ee_link", "x,y", "joint1,joint2", q_locked=np.array(PAPER_Q0))
    return Experiment(
        nominal=nominal,
        true_robot=true_robot,
        parameters=parameters,
        task=task,
        trajectory=PaperCircle(),
        settings=PAPER_SETTINGS if settings is None else settings,
        q0=np.array(PAPER_Q0),
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        seed=seed,
    )


__all__ = ["PAPER_SETTINGS", "paper_experiment", "robot_path"]
