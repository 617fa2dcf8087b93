"""The streaming estimator over a log rejects bad samples and keeps its state."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.streaming import LearningLawEstimator
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


def test_learning_law_estimator_rejects_bad_samples_and_keeps_its_state():
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    task = Task.create(robot, "tool0", "x,y,z", entry.joints, square=False)
    parameters = ParameterSet(robot, chain_parameter_names(robot, "tool0"))
    estimator = LearningLawEstimator(KinematicRegressor(robot, parameters, task))
    q = robot.neutral()
    estimator.observe(0.0, q, np.zeros(3))
    before = estimator.phi_hat.copy()
    for t, q_bad, x_bad in [
        (0.0, q, np.zeros(3)),  # time does not increase
        (np.nan, q, np.zeros(3)),
        (0.1, np.full_like(q, np.nan), np.zeros(3)),
        (0.1, q[:-1], np.zeros(3)),
        (0.1, q, np.zeros(2)),
    ]:
        with pytest.raises(InvalidArgument):
            estimator.observe(t, q_bad, x_bad)
    np.testing.assert_array_equal(estimator.phi_hat, before)
    assert estimator.last_t == 0.0
