"""Designed and active excitations: gradients against finite differences, limits kept, and the
information they gather against the default excitation's at equal limits."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.active_excitation import ActiveExcitation, bump
from adaptkin.arms.excitation_design import (
    design_excitation,
    excitation_limits,
    held_out_weight,
    information_criterion,
    manipulability_margin,
)
from adaptkin.arms.excitations import build_excitation, peak_motion
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import analyse, chain_parameter_names
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.task import Task
from adaptkin.sim.fourier_excitation import FourierExcitation, fourier_basis

PANDA_JOINTS = "panda_joint1,panda_joint2,panda_joint4"
Q0 = np.array([0.3, -0.4, -1.9])


@pytest.fixture(scope="module")
def panda():
    """The Panda on three joints, its identifiable combinations (base parameters)."""
    robot = load_robot("panda")
    task = Task.create(robot, "panda_hand", "x,y,z", PANDA_JOINTS, robot.neutral())
    selection = ParameterSet(robot, chain_parameter_names(robot, "panda_hand"))
    report = analyse(robot, selection, task, samples=100, seed=0)
    return robot, ParameterSet(robot, report.base_parameters), task


def test_the_fourier_basis_is_the_trajectory_and_its_derivatives(panda):
    robot, parameters, task = panda
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    trajectory = FourierExcitation(KinematicRegressor(robot, parameters, task), Q0, a, b, 0.3)
    times = np.array([0.0, 0.37, 1.9])
    P, V, A = fourier_basis(times, 0.3, 4)
    c = np.hstack([a, b])  # (n, 2L)
    h = 1e-6
    for k, t in enumerate(times):
        q, qdot, qddot = trajectory.joint_motion(t)
        np.testing.assert_allclose(q, Q0 + c @ P[k], atol=1e-12)
        np.testing.assert_allclose(qdot, c @ V[k], atol=1e-12)
        np.testing.assert_allclose(qddot, c @ A[k], atol=1e-12)
        ahead, behind = trajectory.joint_motion(t + h), trajectory.joint_motion(t - h)
        np.testing.assert_allclose(qdot, (ahead[0] - behind[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(qddot, (ahead[1] - behind[1]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(trajectory.joint_motion(0.0)[0], Q0)
    period = trajectory.period
    np.testing.assert_allclose(trajectory.joint_motion(period)[0], Q0, atol=1e-12)


@pytest.mark.parametrize("criterion", ["logdet", "lambda_min"])
def test_the_information_gradient_is_its_finite_difference(panda, criterion):
    robot, parameters, task = panda
    regressor = KinematicRegressor(robot, parameters, task)
    rng = np.random.default_rng(1)
    Q = Q0 + rng.uniform(-0.5, 0.5, size=(12, 3))
    value, gradient, F = information_criterion(regressor, Q, criterion)
    assert np.isfinite(value) and F.shape == (len(parameters), len(parameters))
    h = 1e-6
    for k, j in [(0, 0), (3, 1), (11, 2), (7, 0)]:
        ahead, behind = Q.copy(), Q.copy()
        ahead[k, j] += h
        behind[k, j] -= h
        difference = (
            information_criterion(regressor, ahead, criterion)[0]
            - information_criterion(regressor, behind, criterion)[0]
        ) / (2 * h)
        assert np.isclose(gradient[k, j], difference, rtol=1e-4, atol=1e-7)


def test_the_manipulability_gradient_is_its_finite_difference(panda):
    robot, parameters, task = panda
    regressor = KinematicRegressor(robot, parameters, task)
    Q = np.array([Q0, Q0 + 0.2])
    values, gradient = manipulability_margin(regressor, Q)
    for j in range(3):
        ahead, behind = Q.copy(), Q.copy()
        ahead[:, j] += 1e-6
        behind[:, j] -= 1e-6
        difference = (
            manipulability_margin(regressor, ahead)[0] - manipulability_margin(regressor, behind)[0]
        ) / 2e-6
        np.testing.assert_allclose(gradient[:, j], difference, rtol=1e-4, atol=1e-7)  # forward
    assert np.all(values > 0)


def test_a_design_keeps_its_limits_starts_at_rest_and_beats_the_default_at_equal_limits(panda):
    robot, parameters, task = panda
    default = build_excitation("default", robot, parameters, task, Q0, 10.0)
    velocity, acceleration = peak_motion(default, 10.0)
    limits = excitation_limits(robot, task, Q0, velocity=velocity, acceleration=acceleration)
    design = design_excitation(robot, parameters, task, Q0, limits, starts=1, maxiter=30)
    trajectory = design.trajectory
    times = np.linspace(0.0, trajectory.period, 2001)
    motion = [np.array(m) for m in zip(*(trajectory.joint_motion(t) for t in times), strict=True)]
    q, qdot, qddot = motion
    assert np.all(q >= limits.lower - 1e-9) and np.all(q <= limits.upper + 1e-9)
    assert np.all(np.abs(qdot) <= velocity * (1 + 1e-9))
    assert np.all(np.abs(qddot) <= acceleration * (1 + 1e-9))
    np.testing.assert_allclose(q[0], Q0)
    np.testing.assert_allclose(qdot[0], 0.0, atol=1e-9)
    regressor = KinematicRegressor(robot, parameters, task)
    # the singular-value margin (the log-barrier's) holds between the samples too
    margin = 0.3 * np.linalg.svd(regressor.evaluate(task.configuration(Q0)).J_nominal)[1][-1]
    sigma = [
        np.linalg.svd(regressor.evaluate(task.configuration(qk)).J_nominal)[1][-1] for qk in q[::10]
    ]
    assert min(sigma) >= margin * (1 - 1e-9)
    default_q = np.array([default.joint_sample(t)[0] for t in np.linspace(0, 10.0, 101)[:-1]])
    default_value = information_criterion(regressor, default_q)[0]
    assert design.value > default_value + 1.0  # log det over 10 s: e^1 more information
    with pytest.raises(InvalidArgument, match="criterion"):
        design_excitation(robot, parameters, task, Q0, limits, criterion="trace")


def test_the_bump_and_its_derivatives_vanish_at_both_ends_and_are_its_differences():
    s = np.array([0.0, 0.13, 0.31, 0.5])
    value, first, second = bump(s, 0.5)
    np.testing.assert_allclose([value[0], first[0], second[0]], 0.0, atol=1e-12)
    np.testing.assert_allclose([value[-1], first[-1], second[-1]], 0.0, atol=1e-12)
    h = 1e-6
    ahead, behind = bump(s[1:3] + h, 0.5), bump(s[1:3] - h, 0.5)
    np.testing.assert_allclose(first[1:3], (ahead[0] - behind[0]) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(second[1:3], (ahead[1] - behind[1]) / (2 * h), rtol=1e-6)


class Holder:
    """What the active excitation reads of a controller: ``stack.S``."""

    def __init__(self, S):
        self.stack = type("Stack", (), {"S": S})()


def test_active_deviations_keep_the_limits_return_to_the_base_and_follow_the_information(panda):
    robot, parameters, task = panda
    regressor = KinematicRegressor(robot, parameters, task)
    limits = excitation_limits(robot, task, Q0, velocity=1.0, acceleration=4.0)
    base = design_excitation(robot, parameters, task, Q0, limits, starts=1, maxiter=20).trajectory
    weight = held_out_weight(robot, parameters, task)
    active = ActiveExcitation(regressor, base, limits, seed=2, weight=weight)
    p = len(parameters)
    for t in np.arange(0.0, 2.0, 0.001):
        active.observe(float(t), Holder(np.zeros((p, p))))
    assert len(active.chosen) == 4
    assert any(np.abs(d).max() > 0.01 for d in active.deviations)  # it does deviate
    for boundary in (0.5, 1.0, 1.5):  # back on the base at every segment's end
        for x, y in zip(active.joint_motion(boundary), base.joint_motion(boundary), strict=True):
            np.testing.assert_allclose(x, y, atol=1e-9)
    times = np.linspace(0.0, 1.999, 400)
    motion = [np.array(m) for m in zip(*(active.joint_motion(t) for t in times), strict=True)]
    q, qdot, qddot = motion
    assert np.all(q >= limits.lower - 1e-9) and np.all(q <= limits.upper + 1e-9)
    assert np.all(np.abs(qdot) <= 1.0 + 1e-9) and np.all(np.abs(qddot) <= 4.0 + 1e-9)
    # the choice is the argmax of the criterion of S + predicted: held information rich in
    # every direction but one asks for the deviation that best fills that one
    chosen = []
    for k in range(p):
        S = np.eye(p) * 1e6
        S[k, k] = 0.0
        active.observe(0.0, Holder(S))  # t = 0: starts afresh, same candidates
        chosen.append((S, active.deviations[0]))
    for S, d in chosen:
        own = active._score(S + active.segment_information(0.0, d))
        for _, other in chosen:
            assert own >= active._score(S + active.segment_information(0.0, other)) - 1e-9
    assert any(not np.allclose(d, chosen[0][1]) for _, d in chosen)


def test_arm_experiment_builds_each_excitation_and_refuses_an_unknown_one(panda, monkeypatch):
    import functools

    import adaptkin.arms.excitations as excitations
    from adaptkin.arms.setup import arm_experiment

    # the wiring is tested here, not the design's quality: a short optimisation
    short = functools.partial(excitations.design_excitation, starts=1, maxiter=15)
    monkeypatch.setattr(excitations, "design_excitation", short)

    robot = load_robot("panda")
    kinds = {}
    for kind in ("designed", "active"):
        setup = arm_experiment(
            robot, "panda_hand", "x,y,z", PANDA_JOINTS, duration=1.0, rate=200.0, excitation=kind
        )
        kinds[kind] = type(setup.trajectory)
        result = setup.run()
        assert np.all(np.isfinite(result.phi_hat[-1]))
    assert kinds == {"designed": FourierExcitation, "active": ActiveExcitation}
    with pytest.raises(InvalidArgument, match="excitation"):
        arm_experiment(robot, "panda_hand", "x,y,z", PANDA_JOINTS, excitation="random")


def test_a_design_for_parameters_that_are_not_identifiable_is_refused(panda):
    robot, _, task = panda
    everything = ParameterSet(robot, chain_parameter_names(robot, "panda_hand"))  # rank-deficient
    with pytest.raises(InvalidArgument, match="identifiable"):
        design_excitation(robot, everything, task, Q0, starts=1, maxiter=3)
