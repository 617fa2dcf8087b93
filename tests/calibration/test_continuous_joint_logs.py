"""Logs of arms with continuous joints (Pinocchio's (cos, sin) pair): the Kinova end to end
through ``adaptkin identify``, and a ``run.npz`` read back as a log gives angles, not cosines."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.io.logs import read_log
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

FRAME = "j2s6s200_end_effector"
Q0 = np.array([0.3, 3.4, 1.6, -0.4, 1.9, 0.7])


@pytest.fixture(scope="module")
def kinova():
    entry = get_robot("kinova")
    nominal = Robot.from_urdf(entry.urdf_path, entry.package_dirs)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, FRAME))
    rng = np.random.default_rng(11)
    phi_true = parameters.nominal + rng.normal(0.0, 3e-3, size=len(parameters))
    true_robot = parameters.apply(nominal, phi_true)
    task = Task.create(nominal, FRAME, "x,y,z", entry.joints, square=False)
    return entry, nominal, true_robot, task


def test_the_kinova_has_continuous_joints_in_the_log(kinova):
    _, nominal, _, task = kinova
    sizes = [nominal.model.joints[nominal.joint_id(j)].nq for j in task.joints]
    assert sizes == [2, 1, 1, 2, 1, 2]


def _tool_positions(robot: Robot, joints, angles: np.ndarray) -> np.ndarray:
    q = robot.configurations(joints, angles)
    return np.array([robot.frame_position(qk, FRAME) for qk in q])


def test_identify_on_a_kinova_log_lands_near_the_truth(kinova, tmp_path):
    entry, nominal, true_robot, task = kinova
    times = jittered_times(40.0, 100.0, seed=3)
    # wide swings, so that the continuous joints pass +-pi (where cos alone is ambiguous)
    q = excitation(times, Q0, [2.5, 0.6, 0.6, 2.5, 0.8, 2.5], seed=4)
    log = simulate_log(true_robot, task, times, q, SensorModel(outliers=0), seed=5)
    path = log.write(tmp_path / "kinova.csv")
    result = CliRunner().invoke(
        main,
        ["identify", "--urdf", str(entry.urdf_path), "--log", str(path), "--frame", FRAME,
         "--joints", ",".join(entry.joints), "--out", str(tmp_path / "out")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    calibrated = Robot.from_urdf(tmp_path / "out" / "calibrated.urdf", entry.package_dirs)
    rng = np.random.default_rng(9)
    probe = Q0 + rng.uniform(-2.0, 2.0, size=(40, 6)) * [1, 0.3, 0.3, 1, 0.4, 1]
    truth = _tool_positions(true_robot, task.joints, probe)
    error = np.linalg.norm(_tool_positions(calibrated, task.joints, probe) - truth, axis=1)
    nominal_error = np.linalg.norm(_tool_positions(nominal, task.joints, probe) - truth, axis=1)
    assert nominal_error.max() > 5e-3
    assert error.max() < 0.1 * nominal_error.max()
    assert error.max() < 1e-3


def test_a_run_read_as_a_log_gives_angles_of_continuous_joints(kinova, tmp_path):
    _, nominal, _, task = kinova
    rng = np.random.default_rng(2)
    angles = rng.uniform(-3.0, 3.0, size=(30, 6))  # beyond +-pi/2: cos alone cannot say
    q_full = nominal.configurations(task.joints, angles)
    K = len(angles)
    run = RunResult(
        t=np.arange(K) * 0.01, x=np.zeros((K, 3)), x_desired=np.zeros((K, 3)),
        e=np.zeros((K, 3)), tau=np.zeros((K, 6)), q=q_full, phi_hat=np.zeros((K, 1)),
        phi_true=np.zeros(1), phi_initial=np.zeros(1), param_names=["a.x"],
        lambda_min=np.zeros(K), sigma_min=np.zeros(K), axes=["x", "y", "z"],
        joints=list(task.joints), frame=FRAME,
    )  # fmt: skip
    path = run.save(tmp_path / "run.npz")
    log = read_log(path, robot=nominal)
    assert log.joints == task.joints
    np.testing.assert_allclose(log.q, angles, atol=1e-12)
    np.testing.assert_allclose(nominal.configurations(log.joints, log.q), q_full, atol=1e-12)
