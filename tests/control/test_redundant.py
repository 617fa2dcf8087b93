"""Redundant tasks: the damped pseudo-inverse law with a null-space motion, and a Panda run."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin._kernels.control import redundant_command
from adaptkin.apps.accuracy import held_out
from adaptkin.arms.setup import arm_experiment, chain_joints, load_robot
from adaptkin.control.controller import AdaptiveController
from adaptkin.control.law import null_space_reference, redundant_solve
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task


def kernel(J, rhs, z, threshold=1e-3, max_damping=1e-2):
    m, n = J.shape
    tau, work = np.zeros(n), [np.zeros((m, m)) for _ in range(3)]
    sigma = redundant_command(
        J, rhs.copy(), z, threshold, max_damping, work[0], work[1], work[2], np.zeros(m),
        np.zeros(m), tau,
    )  # fmt: skip
    return tau, sigma


@pytest.mark.parametrize("shape", [(3, 7), (2, 5), (6, 7)])
def test_the_kernel_is_the_numpy_definition_well_conditioned_and_near_singular(shape):
    rng = np.random.default_rng(1)
    for scale in (1.0, 1e-4):  # the second is below the threshold: damped
        J = rng.normal(size=shape)
        J[0] *= scale
        rhs, z = rng.normal(size=shape[0]), rng.normal(size=shape[1])
        tau, sigma = kernel(J, rhs, z)
        expected, expected_sigma = redundant_solve(J, rhs, z, 1e-3, 1e-2)
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-12)
        assert np.isclose(sigma, expected_sigma, rtol=1e-8)
        assert np.isclose(sigma, np.linalg.svd(J, compute_uv=False)[-1], rtol=1e-6)


def test_undamped_the_task_rows_see_the_rhs_and_z_moves_only_the_null_space():
    rng = np.random.default_rng(2)
    J, rhs, z = rng.normal(size=(3, 7)), rng.normal(size=3), rng.normal(size=7)
    tau, _ = redundant_solve(J, rhs, z, 1e-3, 1e-2)
    np.testing.assert_allclose(J @ tau, rhs, atol=1e-12)
    minimum_norm = np.linalg.pinv(J) @ rhs
    np.testing.assert_allclose(redundant_solve(J, rhs, 0 * z, 1e-3, 1e-2)[0], minimum_norm)
    null = tau - minimum_norm
    np.testing.assert_allclose(J @ null, 0.0, atol=1e-12)
    projector = np.eye(7) - np.linalg.pinv(J) @ J
    np.testing.assert_allclose(null, projector @ z, atol=1e-12)


def test_null_space_reference_follows_the_joint_reference():
    z = null_space_reference(np.zeros(2), np.array([0.1, -0.2]), np.array([1.0, 0.0]), 2.0)
    np.testing.assert_allclose(z, [1.2, -0.4])


def panda_task(joints):
    robot = load_robot("panda")
    task = Task.create(robot, "panda_hand", "x,y,z", joints, square=False)
    return robot, ParameterSet(robot, ["panda_joint2.*", "panda_joint4.*"]), task


def test_a_controller_step_on_a_redundant_task_is_the_pseudo_inverse_law():
    robot, parameters, task = panda_task(chain_joints(load_robot("panda"), "panda_hand"))
    controller = AdaptiveController(robot, parameters, task)
    q = task.configuration(np.array([0.1, -0.3, 0.2, -1.8, 0.1, 1.5, 0.3]))
    z = np.linspace(-0.2, 0.2, 7)
    xd, xd_dot = np.array([0.4, 0.1, 0.5]), np.array([0.01, -0.02, 0.03])
    x = controller.regressor.evaluate(q).x_nominal
    tau = controller.step(0.0, q, x, xd, xd_dot, null_velocity=z)
    kin = controller.regressor.evaluate(q)
    Jhat = kin.jacobian(controller.phi_hat - parameters.nominal)
    rhs = xd_dot + controller.control_gain * (xd - x)
    expected, sigma = redundant_solve(Jhat, rhs, z, 1e-3, 1e-2)
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-12)
    assert np.isclose(controller.last_sigma_min, sigma, rtol=1e-8)
    with pytest.raises(InvalidArgument, match="null_velocity"):
        controller.step(0.001, q, x, xd, xd_dot, null_velocity=np.zeros(3))


def test_fewer_joints_than_axes_and_a_null_velocity_on_a_square_task_are_refused():
    robot, parameters, task = panda_task("panda_joint1,panda_joint2")
    with pytest.raises(InvalidArgument, match="n >= m"):
        AdaptiveController(robot, parameters, task)
    square = Task.create(robot, "panda_hand", "x,y,z", "panda_joint1,panda_joint2,panda_joint4")
    controller = AdaptiveController(robot, parameters, square)
    with pytest.raises(InvalidArgument, match="no null space"):
        controller.step(0.0, square.q_locked, np.zeros(3), np.zeros(3), np.zeros(3), None, None,
                        np.zeros(3))  # fmt: skip


def test_panda_with_all_seven_joints_identifies_every_combination_and_tracks_within_1_mm():
    """Issue 16 item 5: a 3-D task on the whole chain, noise-free, seeded."""
    robot = load_robot("panda")
    joints = chain_joints(robot, "panda_hand")
    setup = arm_experiment(robot, "panda_hand", "x,y,z", joints, duration=6.0, seed=3)
    assert setup.task.n_joints == 7 and len(setup.parameters) == setup.report.rank
    result = setup.run()
    assert np.ptp(result.q[:, list(setup.task.q_indices)], axis=0).min() > 0.3  # all move
    scorer = held_out(setup, seed=3)  # random configurations of all seven joints
    assert scorer.rms(result.phi_hat[-1]) < 1e-6  # [m]: < 0.001 mm
    assert scorer.rms(setup.parameters.nominal) > 1e-3  # the nominal model was mm off
    error = np.linalg.norm(result.e, axis=1)
    assert error[0] > 1e-3  # the start is off by more than the bound...
    assert error[result.t >= 3.0].max() < 1e-3  # ... and once the estimate converged, < 1 mm
