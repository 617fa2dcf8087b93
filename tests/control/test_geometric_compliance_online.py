"""Gravity compliances online: the compiled step and the information rebuild evaluate the
compliant model exactly as the batch fit's linearisation does (whose columns have their own
finite-difference tests), nominal compliances deflect the controller's model too, and a seeded
simulated run of a compliant UR5 converges to its compliances and geometry (noise-free), and to
within 1.5 times the batch fit on the same run (0.1 mm noise)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.control.rebuild import Rebuild
from adaptkin.control.reservoir import Reservoir
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

FRAME = "tool0"
TRUE = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4, "wrist_1_joint": -1e-4}


@pytest.fixture(scope="module")
def ur5():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    names = preset_names(robot, FRAME, "full", True, True, compliance=True)
    geometry = GeometricModel(robot, FRAME, names)
    rng = np.random.default_rng(7)
    theta = rng.normal(0.0, 2e-3, geometry.size)
    for joint, value in TRUE.items():
        theta[geometry.names.index(f"{joint}.compliance")] = value
    task = Task.create(robot, FRAME, "x,y,z", robot.one_dof_joint_names, square=False)
    q = rng.uniform(-np.pi, np.pi, (30, robot.model.nq))
    return robot, geometry, theta, task, q


def test_the_compiled_step_evaluates_the_compliant_model(ur5):
    robot, geometry, theta, task, q = ur5
    ctl = GeometricController(geometry, task, theta_initial=theta)
    lin = geometry.linearize(theta)
    for k in range(3):
        ctl.step(0.01 * k, q[k], None, np.zeros(3), np.zeros(3), null_velocity=np.zeros(6))
        expected = lin.evaluate(q[k])
        np.testing.assert_allclose(ctl.arrays.x, expected.x, atol=1e-13)
        np.testing.assert_allclose(ctl.arrays.Y6, expected.Y, atol=1e-12)
        np.testing.assert_allclose(ctl.arrays.Jq, expected.J, atol=1e-12)
        column = geometry.names.index("elbow_joint.compliance")
        assert np.linalg.norm(ctl.arrays.Y6[:3, column]) > 1e-3  # torque-scaled, not zero


def test_nominal_compliances_deflect_the_controllers_model(ur5):
    robot, _, _, task, q = ur5
    names = preset_names(robot, FRAME, "full", True, True)
    known = GeometricModel(robot, FRAME, names, compliance=TRUE)
    rigid = GeometricModel(robot, FRAME, names)
    ctl = GeometricController(known, task)
    ctl.step(0.0, q[0], None, np.zeros(3), np.zeros(3), null_velocity=np.zeros(6))
    np.testing.assert_allclose(ctl.arrays.x, known.linearize(np.zeros(known.size)).evaluate(
        q[0]).x, atol=1e-13)  # fmt: skip
    assert np.linalg.norm(ctl.arrays.x - rigid.linearize(np.zeros(rigid.size)).evaluate(
        q[0]).x) > 1e-3  # fmt: skip


def test_the_rebuild_sums_the_compliant_regressors(ur5):
    robot, geometry, theta, task, q = ur5
    ctl = GeometricController(geometry, task)
    lin = geometry.linearize(theta)
    x = lin.evaluate_many(q)[0] + np.random.default_rng(8).normal(0.0, 1e-3, (len(q), 3))
    reservoir = Reservoir(100, robot.model.nq)
    for k in range(len(q)):
        reservoir.offer(float(k), q[k], x[k], np.eye(3), 0.0)
    rebuild = Rebuild(lin, ctl.arrays, q[:1])
    assert rebuild.advance(reservoir, 100, 1)
    S, b = np.zeros((geometry.size, geometry.size)), np.zeros(geometry.size)
    for k in range(len(q)):  # the module's sums, from the batch linearisation
        m = lin.evaluate(q[k])
        Y = m.Y[:3]
        S += Y.T @ Y
        b += Y.T @ (x[k] - m.x + Y @ theta)
    np.testing.assert_allclose(rebuild.S, S, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(rebuild.b, b, rtol=1e-10, atol=1e-12)


@functools.cache
def simulated(noise_std: float, compliant: bool = True):  # type: ignore[no-untyped-def]
    nominal = Robot.from_urdf(get_robot("ur5").urdf_path)
    return simulate_geometry(nominal, FRAME, "x,y,z,rx,ry,rz", None, "full", base=True,
                             marker=True, duration=10.0, rate=250.0, noise_std=noise_std,
                             true_compliance=TRUE if compliant else None,
                             compliance=compliant)  # fmt: skip


def test_a_noise_free_run_converges_to_the_compliances_and_the_arm():
    sim = simulated(0.0)
    names, final = sim.experiment.geometry.names, sim.run.theta_final
    online = set(sim.experiment.estimated_geometry.names)
    for joint, value in TRUE.items():
        assert f"{joint}.compliance" in online
        assert final[names.index(f"{joint}.compliance")] == pytest.approx(value, rel=1e-6)
    assert sim.held_out["online"] < 1e-9  # m, over 200 held-out configurations
    assert sim.held_out["nominal"] > 0.01
    assert any("online estimate of the compliances" in line for line in sim.lines())


def test_with_noise_online_is_within_one_and_a_half_times_the_batch_fit():
    sim = simulated(1e-4)
    assert sim.held_out["online"] <= 1.5 * sim.held_out["batch"]
    assert sim.held_out["online"] < 1e-3  # against 24-96 mm nominal


def test_a_compliant_arm_is_tracked_as_well_as_a_rigid_one():
    """The control law's Jacobian is the compliant model's with respect to the measured joints
    (``J(q') (I + C dtau_g/dq)``): with it, the tracking error of the compliant arm in the last
    half of the run is that of the same run on a rigid arm (the rate's lag, about 1 mm at
    250 Hz); without the ``C dtau_g/dq`` term it stayed 2.5 times as large."""
    after = {c: simulated(0.0, c).tracking_after(5.0) for c in (True, False)}
    assert after[True] is not None and after[False] is not None
    assert after[True] <= 1.25 * after[False]
