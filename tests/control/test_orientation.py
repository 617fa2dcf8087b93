"""Orientation axes: the error, the desired orientation and angular velocity, closed loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.excitation import reachable_excitation
from adaptkin.arms.setup import ARM_SETTINGS, load_robot
from adaptkin.control.controller import AdaptiveController
from adaptkin.control.law import orientation_error
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.starts import choose_start
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment

POSE = "x,y,z,rx,ry,rz"


@pytest.fixture(scope="module")
def ur5():
    robot = load_robot("ur5")
    parameters = ParameterSet(robot, ["elbow_joint.z", "wrist_1_joint.z"])
    task = Task.create(robot, "tool0", POSE, robot.one_dof_joint_names)
    start = choose_start(robot, parameters, task)
    task = Task.create(robot, "tool0", POSE, task.joints, task.configuration(start))
    return robot, parameters, task, start


def test_orientation_error_is_zero_at_target_and_the_rotation_vector_otherwise() -> None:
    rng = np.random.default_rng(0)
    R = pin.exp3(rng.normal(size=3))
    np.testing.assert_allclose(orientation_error(R, R), 0.0, atol=1e-12)
    w = np.array([0.1, -0.2, 0.05])
    np.testing.assert_allclose(orientation_error(R, pin.exp3(w) @ R), w, atol=1e-12)


def test_orientation_error_rate_is_omega_desired_minus_omega() -> None:
    rng = np.random.default_rng(1)
    R, R_d = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
    R_d = pin.exp3(1e-4 * rng.normal(size=3)) @ R  # small error
    omega, omega_d, h = rng.normal(size=3), rng.normal(size=3), 1e-7
    e0 = orientation_error(R, R_d)
    e1 = orientation_error(pin.exp3(omega * h) @ R, pin.exp3(omega_d * h) @ R_d)
    np.testing.assert_allclose((e1 - e0) / h, omega_d - omega, atol=1e-3)


def test_excitation_angular_velocity_matches_finite_differences(ur5) -> None:
    robot, parameters, task, start = ur5
    trajectory = reachable_excitation(robot, parameters, task, start, duration=4.0)
    rows = np.array(task.rows) >= 3
    h = 1e-6
    for t in (0.3, 1.1, 2.7):
        _, xd_dot = trajectory.sample(t)
        R0, R1 = trajectory.rotation(t), trajectory.rotation(t + h)
        omega_fd = pin.log3(R1 @ R0.T) / h  # world angular velocity
        np.testing.assert_allclose(xd_dot[rows], omega_fd, atol=1e-5)
        pose = robot.frame_pose(task.configuration(trajectory.joint_sample(t)[0]), "tool0")
        np.testing.assert_allclose(trajectory.rotation(t), pose.rotation, atol=1e-12)


def test_orientation_task_needs_the_rotations(ur5) -> None:
    robot, parameters, task, start = ur5
    controller = AdaptiveController(robot, parameters, task)
    q = task.configuration(start)
    with pytest.raises(InvalidArgument, match="rotation"):
        controller.step(0.0, q, np.zeros(6), np.zeros(6), np.zeros(6))


def test_closed_loop_pose_error_decays_from_an_offset_start(ur5) -> None:
    robot, parameters, task, start = ur5
    trajectory = reachable_excitation(robot, parameters, task, start, duration=3.0)
    offset = start + 0.05 * np.array([1, -1, 1, -1, 1, -1])
    experiment = Experiment(
        robot,
        robot.copy(),
        parameters,
        task,
        trajectory,
        ARM_SETTINGS,
        q0=offset,
        duration=3.0,
        rate=500.0,
    )
    result = experiment.run()
    rotation = np.linalg.norm(result.e[:, 3:], axis=1)
    position = np.linalg.norm(result.e[:, :3], axis=1)
    assert rotation[0] > 0.05
    # exp(-1.5 * 3) = 0.011; the zero-order hold of the 500 Hz loop adds a floor of ~2e-3 rad
    assert rotation[-1] < 0.011 * rotation[0] + 3e-3
    assert position[-1] < 0.011 * position[0] + 1e-3
