"""Mimic joints follow their masters: configurations, tasks, the kinematic regressor.

Fixture ``tests/data/test_mimic_fingers.urdf``: finger_b_joint mimics finger_a_joint with
``q_b = -1.5 q_a + 0.1``. The reference is Pinocchio's model loaded *without* mimic support, with
finger_b's coordinate filled by hand from that relation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.setup import chain_joints
from adaptkin.exceptions import InvalidArgument, InvalidTask
from adaptkin.model.mimic import frame_kinematic_regressor
from adaptkin.model.robot import Robot, URDFWarning
from adaptkin.model.task import Task

FINGERS = Path(__file__).parents[1] / "data" / "test_mimic_fingers.urdf"
JOINTS = ["joint1", "joint2", "joint3", "finger_a_joint"]


def independent_positions(frame: str, q_active: np.ndarray) -> np.ndarray:
    """Positions of ``frame`` [m] at joint1..3, finger_a (K, 4), finger_b = -1.5 finger_a + 0.1."""
    model = pin.buildModelFromUrdf(str(FINGERS))  # finger_b independent
    data = model.createData()
    fid = model.getFrameId(frame)
    out = []
    for row in q_active:
        q = np.r_[row, -1.5 * row[3] + 0.1]
        pin.framesForwardKinematics(model, data, q)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


@pytest.fixture(scope="module")
def fingers() -> Robot:
    return Robot.from_urdf(FINGERS)


def test_the_mimic_relation_is_read_from_the_urdf(fingers) -> None:
    relation = fingers.mimic["finger_b_joint"]
    assert (relation.master, relation.multiplier, relation.offset) == ("finger_a_joint", -1.5, 0.1)
    assert fingers.model.nq == 4  # finger_b has no coordinate of its own
    assert "finger_b_joint" not in fingers.one_dof_joint_names


def test_configurations_fill_the_mimic_joint_from_its_master(fingers) -> None:
    rng = np.random.default_rng(0)
    q_active = rng.uniform(-0.5, 0.5, size=(6, 4))
    q = fingers.configurations(JOINTS, q_active)
    ours = np.array([fingers.frame_position(qk, "tip_b") for qk in q])
    np.testing.assert_allclose(ours, independent_positions("tip_b", q_active), atol=1e-14)
    # a logged mimic column is ignored (the master decides)
    with_mimic = fingers.configurations(
        [*JOINTS, "finger_b_joint"], np.c_[q_active, q_active[:, :1]]
    )
    np.testing.assert_array_equal(with_mimic, q)
    # but a mimic column without its master cannot be followed: an error names the master
    with pytest.raises(InvalidArgument, match="give finger_a_joint"):
        fingers.configurations(["joint1", "finger_b_joint"], q_active[:, :2])


def test_a_task_names_the_master_not_the_mimic_joint(fingers) -> None:
    with pytest.raises(InvalidTask, match="mimics 'finger_a_joint'"):
        Task.create(fingers, "tip_b", "x,y,z", ["joint1", "joint2", "finger_b_joint"])
    task = Task.create(fingers, "tip_b", "x,y,z", ["joint1", "joint2", "finger_a_joint"])
    assert task.joints[-1] == "finger_a_joint"
    assert chain_joints(fingers, "tip_b") == JOINTS


@pytest.mark.parametrize("reference", [pin.LOCAL, pin.LOCAL_WORLD_ALIGNED])
def test_kinematic_regressor_formula_is_pinocchios(fingers, reference) -> None:
    # Pinocchio's algorithm refuses mimic models; on the model without mimic, compare the formula
    plain = pin.buildModelFromUrdf(str(FINGERS))
    data = plain.createData()
    for frame in ("tip_b", "tip_a", "link2"):
        fid = plain.getFrameId(frame)
        for q in (pin.randomConfiguration(plain) for _ in range(3)):
            pin.computeFrameJacobian(plain, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            pin.updateFramePlacement(plain, data, fid)
            expected = pin.computeFrameKinematicRegressor(plain, data, fid, reference)
            from adaptkin.model import mimic

            formula = mimic._kinematic_regressor_formula(plain, data, fid, reference)
            np.testing.assert_allclose(formula, expected, atol=1e-14)
    # and on the mimic model it runs (Pinocchio's raises)
    model, data = fingers.model, fingers.data
    fid = fingers.frame_id("tip_b")
    pin.computeFrameJacobian(model, data, fingers.neutral(), fid, pin.LOCAL_WORLD_ALIGNED)
    pin.updateFramePlacement(model, data, fid)
    with pytest.raises(Exception, match="Mimic"):
        pin.computeFrameKinematicRegressor(model, data, fid, reference)
    assert frame_kinematic_regressor(model, data, fid, reference).shape == (6, 6 * 5)


def test_a_mimic_joint_before_its_master_loads_independent_with_a_warning(tmp_path) -> None:
    # Pinocchio orders a link's children by joint name and needs the master first: renamed so
    # that the mimic joint (finger_b_joint) sorts before its master, as in example-robot-data's
    # TALOS gripper, the file loads without mimic support and says which joints that leaves free
    text = FINGERS.read_text().replace("finger_a_joint", "finger_z_joint")
    path = tmp_path / "late_master.urdf"
    path.write_text(text)
    with pytest.warns(URDFWarning, match=r"finger_b_joint \(mimics finger_z_joint\)"):
        robot = Robot.from_urdf(path)
    assert robot.model.nq == 5 and robot.mimic == {}
    assert "finger_b_joint" in robot.one_dof_joint_names
    # the arm and the master's finger are Pinocchio's model without mimic support, exactly
    reference = pin.buildModelFromUrdf(str(FINGERS))
    data = reference.createData()
    q = np.array([0.3, -0.4, 0.5, 0.2, 0.0])
    pin.framesForwardKinematics(reference, data, q)
    expected = data.oMf[reference.getFrameId("tip_a")].translation
    names = ["joint1", "joint2", "joint3", "finger_z_joint"]
    ours = robot.frame_position(robot.configurations(names, q[None, :4])[0], "tip_a")
    np.testing.assert_allclose(ours, expected, atol=1e-14)
