"""Mimic joints in identification, simulation and export: a point on the mimic finger.

The truth moves finger_b by its mimic relation (``q_b = -1.5 q_a + 0.1``, computed by hand on
Pinocchio's model without mimic support); the log holds joint1..3 and finger_a only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.pipeline import simulate_arm
from adaptkin.calibration.identifiability import chain_parameter_names, random_configurations
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import excitation, jittered_times

FINGERS = Path(__file__).parents[1] / "data" / "test_mimic_fingers.urdf"
JOINTS = ("joint1", "joint2", "joint3", "finger_a_joint")


def true_positions(true_urdf: Path, q_active: np.ndarray) -> np.ndarray:
    model = pin.buildModelFromUrdf(str(true_urdf))  # no mimic support: finger_b by hand
    data = model.createData()
    fid = model.getFrameId("tip_b")
    x = []
    for row in q_active:
        pin.framesForwardKinematics(model, data, np.r_[row, -1.5 * row[3] + 0.1])
        x.append(data.oMf[fid].translation.copy())
    return np.array(x)


@pytest.fixture(scope="module")
def setting(tmp_path_factory):
    nominal = Robot.from_urdf(FINGERS)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tip_b"))
    rng = np.random.default_rng(3)
    phi_true = parameters.nominal + 0.004 * rng.standard_normal(len(parameters))
    folder = tmp_path_factory.mktemp("mimic")
    from adaptkin.arms.setup import export_urdf

    true_urdf = export_urdf(nominal, parameters, phi_true, folder / "true.urdf")
    times = jittered_times(20.0, 50.0, seed=1)
    q = excitation(times, np.array([0.2, 0.3, -0.4, 0.1]), [1.0, 1.0, 1.0, 0.5], seed=2)
    log = MeasurementLog(times, JOINTS, q, ("x", "y", "z"), true_positions(true_urdf, q))
    return nominal, parameters, true_urdf, log, folder


def test_identify_follows_the_mimic_relation_without_a_mimic_column(setting) -> None:
    nominal, parameters, true_urdf, log, _ = setting
    task = Task.create(nominal, "tip_b", "x,y,z", JOINTS, square=False)
    ident = identify_from_log(nominal, parameters, task, log)
    assert ident.absolute_fit.sigma < 1e-9
    model = parameters.apply(nominal, ident.calibrated)
    held_out = random_configurations(nominal, task, 30, seed=9)
    q_active = np.array([task.active(q) for q in held_out])
    predicted = np.array([model.frame_position(q, "tip_b") for q in held_out])
    np.testing.assert_allclose(predicted, true_positions(true_urdf, q_active), atol=1e-9)


def test_identify_command_exports_a_urdf_that_keeps_the_mimic(setting) -> None:
    nominal, _, true_urdf, log, folder = setting
    log.write(folder / "log.csv")
    out = folder / "identified"
    result = CliRunner().invoke(
        main,
        ["identify", "--urdf", str(FINGERS), "--log", str(folder / "log.csv"), "--frame",
         "tip_b", "--joints", ",".join(JOINTS), "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    calibrated = Robot.from_urdf(out / "calibrated.urdf")
    assert calibrated.mimic["finger_b_joint"].multiplier == -1.5
    rng = np.random.default_rng(4)
    q_active = rng.uniform(-0.5, 0.5, size=(20, 4))
    q = calibrated.configurations(JOINTS, q_active)
    predicted = np.array([calibrated.frame_position(qk, "tip_b") for qk in q])
    np.testing.assert_allclose(predicted, true_positions(true_urdf, q_active), atol=1e-9)


def test_simulation_drives_the_mimic_finger_through_its_master(setting) -> None:
    nominal, _, true_urdf, _, _ = setting
    truth = Robot.from_urdf(true_urdf)
    joints = "joint1,joint2,finger_a_joint"
    simulation = simulate_arm(nominal, frame="tip_b", joints=joints, true_robot=truth, duration=5.0)
    assert simulation.validation.rms_nominal_mm > 1.0
    assert simulation.validation.max_calibrated_mm < 1e-4
    task = simulation.setup.task
    calibrated = simulation.setup.calibrated_robot(simulation.result.phi_final)
    q_active = np.array([task.active(q) for q in random_configurations(nominal, task, 20, 5)])
    full = np.c_[q_active[:, :2], np.zeros(len(q_active)), q_active[:, 2]]
    full[:, 2] = task.q_locked[2]  # joint3 stays locked
    predicted = np.array(
        [calibrated.frame_position(q, "tip_b") for q in calibrated.configurations(JOINTS, full)]
    )
    np.testing.assert_allclose(predicted, true_positions(true_urdf, full), atol=1e-7)
