"""The batch regressor equals the single evaluation on arms with revolute, continuous, prismatic
and tilted joints, and falls back to it for joints it does not model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.model.batch_regressor import BatchRegressor
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

DATA = Path(__file__).parents[1] / "data"


def _robot(name: str) -> Robot:
    if name.endswith(".urdf"):
        return Robot.from_urdf(DATA / name)
    return load_robot(name)


@pytest.mark.parametrize(
    "name, frame",
    [("ur5", "tool0"), ("kinova", "j2s6s200_end_effector"), ("panda", "panda_hand"),
     ("test_tilted_prismatic.urdf", None)],
)  # fmt: skip
def test_the_batch_regressor_equals_the_single_evaluation(name, frame):
    robot = _robot(name)
    frame = frame or robot.model.frames[robot.model.nframes - 1].name
    joints = [j for j in robot.one_dof_joint_names
              if robot.joint_id(j) in set(robot.model.supports[robot.model.frames[
                  robot.frame_id(frame)].parentJoint])]  # fmt: skip
    parameters = ParameterSet(robot, chain_parameter_names(robot, frame))
    task = Task.create(robot, frame, "x,y,z", joints, square=False)
    regressor = KinematicRegressor(robot, parameters, task)
    batch = BatchRegressor(regressor)
    assert batch.exact
    rng = np.random.default_rng(1)
    q = robot.configurations(joints, rng.uniform(-3.0, 3.0, size=(50, len(joints))))
    x, Y, c = batch.evaluate_many(q)
    for k in range(len(q)):
        kin = regressor.evaluate(q[k])
        np.testing.assert_allclose(x[k], kin.x_nominal, rtol=0, atol=1e-12)
        np.testing.assert_allclose(Y[k], kin.Y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c[k], kin.c, rtol=0, atol=1e-12)


def test_the_compiled_twin_equals_the_numpy_definition():
    robot = load_robot("kinova")
    frame = "j2s6s200_end_effector"
    joints = list(robot.one_dof_joint_names[:6])
    parameters = ParameterSet(robot, chain_parameter_names(robot, frame))
    task = Task.create(robot, frame, "x,y,z", joints, square=False)
    batch = BatchRegressor(KinematicRegressor(robot, parameters, task))
    q = robot.configurations(joints, np.random.default_rng(2).uniform(-3, 3, size=(200, 6)))
    for a, b in zip(batch.evaluate_compiled(q), batch.evaluate_reference(q), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)
