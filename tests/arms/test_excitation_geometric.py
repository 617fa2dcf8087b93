"""The full geometric model's information for the designed excitation: its Jacobian is the
prediction's, its joint derivative the finite difference, and a design on it keeps its limits."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.excitation_design import design_excitation, excitation_limits
from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.arms.excitation_information import information_value
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import analyse, chain_parameter_names
from adaptkin.calibration.information import GeometricJacobian
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task

JOINTS = "panda_joint1,panda_joint2,panda_joint4"
Q0 = np.array([0.3, -0.4, -1.9])


@pytest.fixture(scope="module")
def panda_full():
    robot = load_robot("panda")
    task = Task.create(robot, "panda_hand", "x,y,z", JOINTS, robot.neutral())
    geometry = GeometricModel(robot, "panda_hand", preset_names(robot, "panda_hand", "full"))
    return robot, task, geometry, GeometricInformation(geometry, task, samples=60, seed=1)


def test_its_jacobian_is_the_predictions_and_its_derivative_the_finite_difference(panda_full):
    robot, task, geometry, info = panda_full
    rng = np.random.default_rng(0)
    Q = Q0 + 0.3 * rng.normal(size=(4, 3))
    A, dA = info(Q)
    full = np.array([task.configuration(q) for q in Q])
    reference = GeometricJacobian(geometry).position_jacobians(full)[:, :, info.columns]
    np.testing.assert_allclose(A, reference, atol=1e-12)
    h = 1e-5
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        central = (info(Q + step)[0] - info(Q - step)[0]) / (2 * h)
        np.testing.assert_allclose(dA[..., j], central, atol=1e-4 * np.abs(central).max())
    # the held-out weight is positive semi-definite on the identified columns
    assert info.weight.shape == (len(info.columns),) * 2
    assert np.linalg.eigvalsh(info.weight).min() > -1e-12


def test_a_design_on_the_full_models_information_keeps_its_limits(panda_full):
    robot, task, geometry, info = panda_full
    selection = ParameterSet(robot, chain_parameter_names(robot, "panda_hand"))
    parameters = ParameterSet(robot, analyse(robot, selection, task, samples=60).base_parameters)
    limits = excitation_limits(robot, task, Q0, velocity=0.8, acceleration=1.5)
    design = design_excitation(
        robot, parameters, task, Q0, limits, starts=1, maxiter=8, source=info, weight=info.weight
    )
    times = np.linspace(0.0, design.trajectory.period, 801)
    motion = [design.trajectory.joint_motion(t) for t in times]
    q, qdot, _ = (np.array(m) for m in zip(*motion, strict=True))
    assert np.all(q >= limits.lower - 1e-9) and np.all(q <= limits.upper + 1e-9)
    assert np.all(np.abs(qdot) <= 0.8 * (1 + 1e-9))
    # the reported value is the full model's criterion of the design, not the translations'
    A, dA = info(q[:-1:8])
    assert design.information.shape == (len(info.columns),) * 2
    assert np.isfinite(design.value)
    assert information_value(A, dA, "heldout", info.weight)[0] == pytest.approx(design.value)


def test_a_prismatic_joint_in_metres_beside_revolute_ones_gets_a_design(tmp_path, monkeypatch):
    """A 0.2 m prismatic joint beside revolute joints of 4-5 rad (``simulate --model full
    --excitation designed`` on an arm built here): scaled as a whole to the tightest joint's
    limits, every random start (and so every optimum) moved too little for a regular
    information, and the design was refused; the starts are then scaled joint by joint."""
    import functools
    import sys
    from pathlib import Path

    import adaptkin.arms.excitations as excitations
    from adaptkin.arms.geometric_setup import geometric_arm_experiment
    from adaptkin.model.robot import Robot

    sys.path.insert(0, str(Path(__file__).parents[1] / "control"))
    from test_geometric_redundant import five_joint_urdf

    short = functools.partial(excitations.design_excitation, starts=1, maxiter=15)
    monkeypatch.setattr(excitations, "design_excitation", short)
    robot = Robot.from_urdf(five_joint_urdf(tmp_path / "five.urdf"))
    experiment = geometric_arm_experiment(robot, "tool", "x,y,z", "j1,j2,j3", "full",
                                          duration=10.0, excitation="designed")  # fmt: skip
    task, trajectory = experiment.task, experiment.excitation
    Q = np.array([trajectory.joint_sample(t)[0] for t in np.linspace(0.0, 10.0, 201)])
    info = GeometricInformation(experiment.geometry, task, samples=60, seed=0)
    value, _, _ = information_value(*info(Q), "logdet")
    assert np.isfinite(value)
    assert np.ptp(Q[:, 2]) > 0.005 and np.all(np.ptp(Q[:, [0, 1]], axis=0) > 0.1)  # [m], [rad]
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all(Q >= lower[:3] - 1e-9) and np.all(Q <= upper[:3] + 1e-9)
