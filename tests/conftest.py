"""Shared fixtures: the paper's arm from robots/, and arms of example-robot-data."""

from __future__ import annotations

import os

# one BLAS thread per test process before numpy loads: the suite runs two processes on two
# cores, and the fits' small products only contend with more threads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import robot_path


@pytest.fixture(scope="session")
def planar() -> Robot:
    return Robot.from_urdf(robot_path("planar_2link"))


def catalogue_robot(name: str) -> Robot:
    entry = get_robot(name)
    return Robot.from_urdf(entry.urdf_path, entry.package_dirs)


@pytest.fixture(scope="session")
def panda() -> Robot:
    return catalogue_robot("panda")


@pytest.fixture(scope="session")
def ur5() -> Robot:
    return catalogue_robot("ur5")


def random_configurations(robot: Robot, count: int, seed: int) -> list[np.ndarray]:
    """Seeded random configurations within the joint limits (+-pi where unbounded)."""
    model = robot.model
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q = pin.neutral(model)
        for joint in model.joints[1:]:
            i, nq = joint.idx_q, joint.nq
            if nq == 1:
                q[i] = rng.uniform(lower[i], upper[i])
            elif nq == 2:  # continuous: (cos, sin)
                angle = rng.uniform(-np.pi, np.pi)
                q[i : i + 2] = np.cos(angle), np.sin(angle)
        out.append(q)
    return out


@pytest.fixture(scope="module")
def ur5_full_model():
    """The UR5's catalogue entry, its robot, and the full model on ``tool0`` with base and
    marker (every origin component and offset of the chain): ``(entry, robot, geometry)``."""
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    return entry, robot, geometry
