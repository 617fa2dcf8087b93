"""Regressor and Jacobian identities against finite differences, on several URDFs.

``x = Y(q) phi + c(q)``; ``W(q, tau) = dY/dt`` along ``qdot = tau``; ``J(q; phi) tau =
W(q, tau) phi + dc/dt``; ``J(q; phihat)`` equals Pinocchio's Jacobian of the estimated model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import catalogue_robot, random_configurations

from adaptkin.arms.catalogue import get_robot
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

H = 1e-6

# (robot name or "planar", frame, axes, parameter patterns)
CASES = [
    ("planar", "ee_link", "x,y", ["joint2.x", "ee_joint.x"]),
    ("planar", "ee_link", "x,y,z", ["*"]),
    ("panda", "panda_hand", "x,y,z", ["panda_joint*", "panda_hand_joint.*"]),
    ("ur5", "tool0", "x,y,z,rx,ry,rz", ["*"]),
    ("kinova", None, "x,y,z", ["*"]),
    ("so_arm100", None, "x,y,z", ["*"]),
    # a point on a finger that mimics an active joint (q_b = -1.5 q_a + 0.1)
    ("mimic_fingers", "tip_b", "x,y,z,rx,ry,rz", ["*"]),
]

MIMIC_FINGERS = Path(__file__).parents[1] / "data" / "test_mimic_fingers.urdf"


def build(name: str, frame: str | None, axes: str, patterns: list[str]):
    if name == "planar":
        from adaptkin.sim.presets import robot_path

        robot = Robot.from_urdf(robot_path("planar_2link"))
        joints = robot.one_dof_joint_names
    elif name == "mimic_fingers":
        robot = Robot.from_urdf(MIMIC_FINGERS)
        joints = ["joint1", "joint2", "joint3", "finger_a_joint"]
    else:
        robot = catalogue_robot(name)
        entry = get_robot(name)
        frame = frame or entry.default_frame
        joints = list(entry.joints)
    chain = joints
    n_axes = len(axes.split(","))
    task = Task.create(
        robot, frame, axes, chain[:n_axes] if n_axes <= len(chain) else chain, square=False
    )
    # all parameters of the chain that move the frame
    parameters = ParameterSet(robot, patterns)
    from adaptkin.exceptions import NotIdentifiable

    try:
        regressor = KinematicRegressor(robot, parameters, task)
    except NotIdentifiable as error:
        parameters = ParameterSet(robot, [n for n in parameters.names if n not in error.parameters])
        regressor = KinematicRegressor(robot, parameters, task)
    return robot, parameters, task, regressor


def position(robot: Robot, parameters: ParameterSet, phi, q, task: Task) -> np.ndarray:
    twin = parameters.apply(robot, phi)
    pose = twin.frame_pose(q, task.frame)
    return pose.translation


def moved(robot: Robot, task: Task, q: np.ndarray, tau: np.ndarray, h: float) -> np.ndarray:
    v = np.zeros(robot.model.nv)
    v[list(task.v_indices)] = tau
    return pin.integrate(robot.model, q, v * h)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}-{c[2]}")
def case(request):
    return build(*request.param)


def test_position_is_affine_in_parameters_with_regressor_y(case):
    robot, parameters, task, regressor = case
    rng = np.random.default_rng(1)
    for q in random_configurations(robot, 5, seed=2):
        kin = regressor.evaluate(q)
        phi = parameters.nominal + rng.normal(0, 0.05, len(parameters))
        x = position(robot, parameters, phi, q, task)
        pos = task.position_rows
        rows = np.array(task.rows)[pos]
        np.testing.assert_allclose((kin.Y @ phi + kin.c)[pos], x[rows], atol=1e-12)


def test_position_regressor_matches_finite_differences(case):
    robot, parameters, task, regressor = case
    pos, rows = task.position_rows, np.array(task.rows)[task.position_rows]
    for q in random_configurations(robot, 4, seed=3):
        Y = regressor.evaluate(q).Y
        for p in range(len(parameters)):
            step = np.zeros(len(parameters))
            step[p] = H
            plus = position(robot, parameters, parameters.nominal + step, q, task)
            minus = position(robot, parameters, parameters.nominal - step, q, task)
            np.testing.assert_allclose(Y[pos, p], (plus - minus)[rows] / (2 * H), atol=1e-6)
        assert np.all(Y[np.setdiff1d(np.arange(task.dim), pos)] == 0)


def test_velocity_regressor_is_time_derivative_of_y(case):
    robot, parameters, task, regressor = case
    rng = np.random.default_rng(4)
    for q in random_configurations(robot, 4, seed=5):
        tau = rng.normal(0, 1, task.n_joints)
        W = regressor.velocity_regressor(q, tau)
        Y_plus = regressor.position_regressor(moved(robot, task, q, tau, H))
        Y_minus = regressor.position_regressor(moved(robot, task, q, tau, -H))
        np.testing.assert_allclose(W, (Y_plus - Y_minus) / (2 * H), atol=1e-6)


def test_jacobian_times_tau_equals_w_phi_plus_c_dot(case):
    robot, parameters, task, regressor = case
    rng = np.random.default_rng(6)
    for q in random_configurations(robot, 4, seed=7):
        tau = rng.normal(0, 1, task.n_joints)
        kin = regressor.evaluate(q)
        c_dot = (
            regressor.evaluate(moved(robot, task, q, tau, H)).c
            - regressor.evaluate(moved(robot, task, q, tau, -H)).c
        ) / (2 * H)
        pos = task.position_rows
        np.testing.assert_allclose(
            (kin.J_nominal @ tau)[pos], (kin.W(tau) @ parameters.nominal + c_dot)[pos], atol=1e-6
        )


def test_estimated_jacobian_equals_pinocchio_on_estimated_model(case):
    robot, parameters, task, regressor = case
    rng = np.random.default_rng(8)
    for q in random_configurations(robot, 4, seed=9):
        phi_hat = parameters.nominal + rng.normal(0, 0.05, len(parameters))
        J_hat = regressor.evaluate(q).jacobian(phi_hat - parameters.nominal)
        twin = parameters.apply(robot, phi_hat)
        J6 = pin.computeFrameJacobian(
            twin.model, twin.data, q, task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_allclose(J_hat, J6[np.ix_(task.rows, task.v_indices)], atol=1e-12)


def test_estimated_jacobian_matches_finite_differences_of_position(case):
    robot, parameters, task, regressor = case
    rng = np.random.default_rng(10)
    pos, rows = task.position_rows, np.array(task.rows)[task.position_rows]
    for q in random_configurations(robot, 3, seed=11):
        phi_hat = parameters.nominal + rng.normal(0, 0.05, len(parameters))
        J_hat = regressor.evaluate(q).jacobian(phi_hat - parameters.nominal)
        for j in range(task.n_joints):
            tau = np.zeros(task.n_joints)
            tau[j] = 1.0
            plus = position(robot, parameters, phi_hat, moved(robot, task, q, tau, H), task)
            minus = position(robot, parameters, phi_hat, moved(robot, task, q, tau, -H), task)
            np.testing.assert_allclose(J_hat[pos, j], (plus - minus)[rows] / (2 * H), atol=1e-6)


def test_paper_regressor_is_the_analytic_one(planar):
    parameters = ParameterSet(planar, ["joint2.x", "ee_joint.x"])
    task = Task.create(planar, "ee_link", "x,y", "joint1,joint2")
    regressor = KinematicRegressor(planar, parameters, task)
    rng = np.random.default_rng(12)
    for _ in range(5):
        q, tau = rng.uniform(-np.pi, np.pi, 2), rng.normal(0, 1, 2)
        s1, c1 = np.sin(q[0]), np.cos(q[0])
        s12, c12 = np.sin(q.sum()), np.cos(q.sum())
        expected = np.array([[-s1 * tau[0], -s12 * tau.sum()], [c1 * tau[0], c12 * tau.sum()]])
        np.testing.assert_allclose(regressor.velocity_regressor(q, tau), expected, atol=1e-14)
