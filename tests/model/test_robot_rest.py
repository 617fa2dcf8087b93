"""Where a task's locked joints stand by default: ``Robot.rest()``, the neutral configuration
moved into the URDF limits where it lies outside them."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.setup import load_robot
from adaptkin.model.task import Task


@pytest.mark.parametrize("name", ["kinova", "panda", "ur5"])
def test_rest_is_within_the_limits_and_neutral_where_neutral_is(name):
    robot = load_robot(name)
    model, neutral, rest = robot.model, robot.neutral(), robot.rest()
    moved = 0
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if joint.nq != 1:  # continuous joints: (cos, sin), neutral (1, 0)
            i = joint.idx_q
            np.testing.assert_array_equal(rest[i : i + joint.nq], neutral[i : i + joint.nq])
            continue
        i = joint.idx_q
        lower, upper = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        assert lower <= rest[i] <= upper, (model.names[joint_id], rest[i], lower, upper)
        if lower <= neutral[i] <= upper:
            assert rest[i] == neutral[i]
        else:
            moved += 1
            assert rest[i] == pytest.approx(0.5 * (lower + upper))
    # the Jaco2's joints 2, 3 and 5 and the Panda's joint 4 are limited away from 0
    assert moved == {"kinova": 3, "panda": 1, "ur5": 0}[name]


def test_a_task_locks_its_other_joints_at_rest():
    kinova = load_robot("kinova")
    task = Task.create(kinova, "j2s6s200_end_effector", "x,y,z",
                       ["j2s6s200_joint_1", "j2s6s200_joint_3", "j2s6s200_joint_5"])  # fmt: skip
    q = task.configuration(np.zeros(3))
    i = kinova.model.joints[kinova.joint_id("j2s6s200_joint_2")].idx_q  # locked
    assert q[i] == kinova.rest()[i] and 0.82 < q[i] < 5.46  # [rad]: within its URDF limits
