"""A simulated UR5 recording (perturbed true arm, 37 ms tracker latency, noise, glitches, a
dropped stretch of joint states, tracker at 60 Hz against joint states at 200 Hz) and its bags."""

from __future__ import annotations

import pytest

from adaptkin.arms.setup import perturbed_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_bag import SimulatedRecording, simulate_recording, write_bag
from adaptkin.sim.simulated_log import SensorModel
from bags.bag_cases import DROPPED, FORMATS, JOINTS, LATENCY, Q0


@pytest.fixture(scope="session")
def ur5_task(ur5: Robot) -> Task:
    return Task.create(ur5, "tool0", "x,y,z", JOINTS, square=False)


@pytest.fixture(scope="session")
def ur5_parameters(ur5: Robot) -> ParameterSet:
    return ParameterSet(ur5, chain_parameter_names(ur5, "tool0"))


@pytest.fixture(scope="session")
def true_ur5(ur5: Robot, ur5_parameters: ParameterSet) -> Robot:
    return perturbed_robot(ur5, ur5_parameters, 2e-3, seed=3)[0]


@pytest.fixture(scope="session")
def recording(true_ur5: Robot, ur5_task: Task) -> SimulatedRecording:
    sensor = SensorModel(noise_std=1e-4, dropout=0.03, outliers=3)
    return simulate_recording(
        true_ur5, ur5_task, Q0, 0.8, duration=20.0, joint_rate=200.0, tracker_rate=60.0,
        latency=LATENCY, dropped=DROPPED, sensor=sensor, seed=5,
    )  # fmt: skip


@pytest.fixture(scope="session")
def bags(tmp_path_factory: pytest.TempPathFactory, recording: SimulatedRecording) -> dict:
    folder = tmp_path_factory.mktemp("bags")
    out = {}
    for storage, (message, _) in FORMATS.items():
        path = folder / ("ur5.bag" if storage == "ros1" else f"ur5_{storage}")
        out[storage] = write_bag(path, recording, storage, message)
    return out
