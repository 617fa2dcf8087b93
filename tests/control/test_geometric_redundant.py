"""The full geometric model on a redundant task (more joints than task axes): the damped
pseudo-inverse law with a null-space motion, as for the translation model
(tests/control/test_redundant.py), and seeded noise-free runs on an arm built here and on the
Panda with all seven joints moving."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.arms.setup import load_robot
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.control.law import redundant_solve
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

JOINT = '<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>\
<origin xyz="{4}" rpy="{5}"/><axis xyz="{6}"/><limit lower="{7}" upper="{8}" effort="1" \
velocity="1"/></joint>'


def five_joint_urdf(path):
    """Revolute, revolute, prismatic, revolute, revolute, a tool off the last axis."""
    links = "".join(f'<link name="{n}"/>' for n in ("base", "l1", "l2", "l3", "l4", "l5", "tool"))
    joints = "".join([
        JOINT.format("j1", "revolute", "base", "l1", "0 0 0.3", "0 0 0", "0 0 1", -2.5, 2.5),
        JOINT.format("j2", "revolute", "l1", "l2", "0.05 0 0.1", "1.5708 0 0", "0 0 1", -2, 2),
        JOINT.format("j3", "prismatic", "l2", "l3", "0.4 0 0", "0 0 0", "1 0 0", 0, 0.2),
        JOINT.format("j4", "revolute", "l3", "l4", "0.1 0 0.02", "0 -1.5708 0", "0 0 1", -2, 2),
        JOINT.format("j5", "revolute", "l4", "l5", "0 0.03 0.15", "0.3 0 0", "0 1 0", -2, 2),
        '<joint name="tool_joint" type="fixed"><parent link="l5"/><child link="tool"/>'
        '<origin xyz="0.02 0 0.12" rpy="0 0 0"/></joint>',
    ])  # fmt: skip
    path.write_text(f'<?xml version="1.0"?><robot name="five">{links}{joints}</robot>')
    return path


@pytest.fixture(scope="module")
def five(tmp_path_factory):
    return Robot.from_urdf(five_joint_urdf(tmp_path_factory.mktemp("arm") / "five.urdf"))


def test_the_step_is_the_pseudo_inverse_law_with_the_null_space_motion(five):
    geometry = GeometricModel(five, "tool", preset_names(five, "tool", "full"))
    task = Task.create(five, "tool", "x,y,z", ["j1", "j2", "j3", "j4", "j5"], square=False)
    controller = GeometricController(geometry, task)
    q = np.array([0.3, -0.4, 0.1, 0.5, -0.2])
    z = np.array([0.2, -0.1, 0.05, 0.3, -0.4])
    xd, xd_dot = np.array([0.5, 0.1, 0.6]), np.array([0.01, -0.02, 0.03])
    tau = controller.step(0.0, q, None, xd, xd_dot, null_velocity=z)
    lin = geometry.linearize(np.zeros(geometry.size)).evaluate(task.configuration(q))
    J = lin.J[:3][:, list(task.v_indices)]
    rhs = xd_dot + controller.control_gain * (xd - lin.x)
    expected, _ = redundant_solve(J, rhs, z, controller.settings.singular_threshold,
                                  controller.settings.max_damping)  # fmt: skip
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(J @ tau, rhs, atol=1e-10)  # undamped: the task rows see rhs
    with pytest.raises(InvalidArgument, match="null_velocity"):
        controller.step(0.001, q, None, xd, xd_dot, null_velocity=np.ones(4))
    square = Task.create(five, "tool", "x,y,z", ["j1", "j2", "j3"])
    with pytest.raises(InvalidArgument, match="square task has no null space"):
        GeometricController(geometry, square).step(0.0, q[:3], None, xd, xd_dot, None, None, z)
    short = Task.create(five, "tool", "x,y,z", ["j1", "j2"], square=False)
    with pytest.raises(InvalidArgument, match="at least as many joints as axes"):
        GeometricController(geometry, short)


def check_run(sim, tracking_mm):
    run = sim.run
    # every identifiable combination: the measured point of the estimate is the true one over
    # configurations of all the joints, each within its limits
    assert sim.held_out["online"] < 1e-6, sim.held_out  # [m]: 0.001 mm
    assert sim.held_out["nominal"] > 1e-3
    # after the learning transient (about 2.5 s here: the controller estimates only the
    # identified columns, so dependent ones no longer add gain along their combinations)
    after = run.t >= 3.0
    assert np.max(np.linalg.norm(run.e[after][:, :3], axis=1)) < tracking_mm * 1e-3
    moved = np.ptp(run.q, axis=0)
    return moved


def test_an_arm_with_a_prismatic_joint_all_five_joints_moving(five):
    sim = simulate_geometry(five, "tool", "x,y,z", "j1,j2,j3,j4,j5", "full", perturb=0.003,
                            perturb_angle=0.01, duration=8.0, seed=1, batch=True)  # fmt: skip
    moved = check_run(sim, 1.0)
    assert np.all(moved[[0, 1, 3, 4]] > 0.3) and moved[2] > 0.02  # [rad], [m]
    assert sim.held_out["batch"] < 1e-9  # the batch fit on the same samples agrees


def test_the_panda_with_all_seven_joints_and_a_3d_task():
    panda = load_robot("panda")
    joints = ",".join(f"panda_joint{i}" for i in range(1, 8))
    sim = simulate_geometry(panda, "panda_hand", "x,y,z", joints, "full", duration=8.0, seed=0,
                            batch=True)  # fmt: skip
    check_run(sim, 1.0)
    assert sim.held_out["batch"] < 1e-9
