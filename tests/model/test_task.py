"""Task validation: square sub-spaces, names, fixed joints."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.exceptions import FrameNotFound, InvalidTask, JointNotFound
from adaptkin.model.task import Task


def test_square_task_builds_with_rows_and_indices(planar):
    task = Task.create(planar, "ee_link", "x,y", "joint1,joint2")
    assert task.rows == (0, 1) and task.v_indices == (0, 1) and task.dim == 2


def test_non_square_task_is_an_error(planar):
    with pytest.raises(InvalidTask, match="not square"):
        Task.create(planar, "ee_link", "x,y,z", "joint1,joint2")


def test_unknown_frame_lists_valid_frames(planar):
    with pytest.raises(FrameNotFound) as caught:
        Task.create(planar, "tool", "x,y", "joint1,joint2")
    assert "ee_link" in str(caught.value) and "tool" in str(caught.value)


def test_unknown_joint_lists_valid_joints(planar):
    with pytest.raises(JointNotFound) as caught:
        Task.create(planar, "ee_link", "x,y", "joint1,elbow")
    assert "elbow" in str(caught.value) and "joint2" in str(caught.value)


def test_fixed_joint_named_as_active_is_an_error(planar):
    with pytest.raises(JointNotFound, match="fixed joints cannot move"):
        Task.create(planar, "ee_link", "x,y", "joint1,ee_joint")


def test_unknown_axis_lists_valid_axes(planar):
    with pytest.raises(InvalidTask, match="rx, ry, rz"):
        Task.create(planar, "ee_link", "x,w", "joint1,joint2")


def test_joint_off_the_frame_chain_is_an_error(panda):
    with pytest.raises(InvalidTask, match="does not move frame"):
        Task.create(panda, "panda_link3", "x,y,z", "panda_joint1,panda_joint2,panda_joint5")


def test_locked_joints_keep_their_values(panda):
    q = panda.neutral() + 0.1
    task = Task.create(panda, "panda_hand", "x,y,z", "panda_joint2,panda_joint4,panda_joint6", q)
    full = task.configuration([1.0, -1.0, 0.5])
    np.testing.assert_array_equal(task.active(full), [1.0, -1.0, 0.5])
    others = np.setdiff1d(np.arange(panda.model.nq), task.q_indices)
    np.testing.assert_array_equal(full[others], q[others])
