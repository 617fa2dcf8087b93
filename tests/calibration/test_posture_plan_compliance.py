"""Posture plans with gravity compliances: a plan for a compliant calibration predicts what
seeded fits reach, a calibration's frames.json deflects the plan's model, the posture prior
draws compliances at their nominal value, and the command line takes --compliance and
--torques-urdf."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.geometric_setup import perturbation
from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.calibration.frames_file import read_frames, write_frames
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.information import (
    GeometricJacobian,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import d_optimal_design
from adaptkin.calibration.posture_plan import measurement_model
from adaptkin.calibration.posture_prior import prior_std
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.task import Task

NOISE = 1e-4
TRUE = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4, "wrist_1_joint": -1e-4}


@pytest.fixture(scope="module")
def ur5():
    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    return robot, task


def test_a_compliant_plan_predicts_what_seeded_fits_reach(ur5) -> None:
    robot, task = ur5
    names = preset_names(robot, "tool0", "full", marker=True, compliance=True)
    geometry = GeometricModel(robot, "tool0", names)
    model = GeometricJacobian(geometry)
    candidates = random_configurations(robot, task, 150, seed=5)
    Q_held = random_configurations(robot, task, 60, seed=6)
    A = model.jacobians(candidates)
    columns = structural_columns(A)
    identified = {geometry.names[k] for k in columns}
    assert {f"{j}.compliance" for j in TRUE} <= identified
    assert "shoulder_pan_joint.compliance" not in identified  # a vertical axis: no torque
    design = d_optimal_design(information_blocks(A, columns, NOISE), 20)
    Q = candidates[design.indices]
    prediction = predict_accuracy(model, Q, NOISE, Q_held, columns)
    errors = []
    for seed in range(8):
        theta = perturbation(geometry, 0.005, 0.005, seed)
        for joint, value in TRUE.items():
            theta[geometry.names.index(f"{joint}.compliance")] = value
        x, _, _ = predict(geometry, theta, Q)
        x += np.random.default_rng(seed + 100).normal(0.0, NOISE, x.shape)
        fit = fit_geometry(geometry, Q, x, settings=FitSettings(outlier_threshold=None))
        errors.append(held_out_rms(geometry, fit.theta, theta, Q_held))
    measured = float(np.sqrt(np.mean(np.square(errors))))
    assert prediction.held_out_rms == pytest.approx(measured, rel=0.2)


def test_the_posture_prior_draws_compliances_at_their_nominal_value(ur5) -> None:
    robot, _ = ur5
    names = preset_names(robot, "tool0", "full", marker=True, compliance=True)
    geometry = GeometricModel(robot, "tool0", names)
    std = prior_std(geometry, 5e-3, 5e-3)
    kinds = np.array([p.kind for p in geometry.parameters])
    assert np.all(std[kinds == "compliance"] == 0.0) and np.all(std[kinds != "compliance"] > 0)


def test_frames_compliances_deflect_the_plan_model(ur5, tmp_path) -> None:
    robot, task = ur5
    base = pin.SE3(pin.rpy.rpyToMatrix(0.01, -0.02, 0.3), np.array([0.5, -0.2, 0.1]))
    marker = np.array([0.01, 0.02, 0.05])
    write_frames(tmp_path / "frames.json", base.translation, pin.rpy.matrixToRpy(base.rotation),
                 "tool0", marker, TRUE, robot.urdf_path)  # fmt: skip
    frames = read_frames(tmp_path / "frames.json")
    measurement = measurement_model(robot, task, "full", True, True, frames=frames)
    assert isinstance(measurement, GeometricJacobian)
    Q = random_configurations(robot, task, 20, seed=1)
    names = preset_names(robot, "tool0", "full", True, True)
    calibrated = GeometricModel(robot, "tool0", names, base=base, marker=marker, compliance=TRUE)
    rigid = GeometricModel(robot, "tool0", names, base=base, marker=marker)
    x_plan = measurement.linearization.evaluate_many(Q)[0]
    x_cal, _, _ = predict(calibrated, np.zeros(calibrated.size), Q)
    x_rigid, _, _ = predict(rigid, np.zeros(rigid.size), Q)
    np.testing.assert_allclose(x_plan, x_cal, atol=1e-12)
    assert np.max(np.abs(x_plan - x_rigid)) > 1e-3  # the deflection is there, millimetres
    with_c = measurement_model(robot, task, "full", True, True, frames=frames, compliance=True)
    assert {f"{j}.compliance" for j in TRUE} <= set(with_c.names)


def test_plan_compliance_on_the_command_line(ur5, tmp_path) -> None:
    robot, _ = ur5
    write_frames(tmp_path / "frames.json", np.zeros(3), np.zeros(3), "tool0", np.zeros(3), TRUE,
                 robot.urdf_path)  # fmt: skip
    runner = CliRunner()
    common = [
        "plan",
        "--robot",
        "ur5",
        "--model",
        "full",
        "--base",
        "--marker",
        "--postures",
        "12",
        "--candidates",
        "200",
        "--held-out",
        "50",
        "--csv",
        str(tmp_path / "p.csv"),
    ]
    frames = ["--frames", str(tmp_path / "frames.json"), "--torques-urdf", str(robot.urdf_path)]
    result = runner.invoke(main, [*common, "--compliance", *frames])
    assert result.exit_code == 0, result.output
    assert "elbow_joint.compliance: std" in result.output and "mrad/Nm" in result.output
    assert (tmp_path / "p.csv").read_text().count("\n") == 13
    refused = runner.invoke(main, [*common, "--compliance", "--peer"])
    assert refused.exit_code == 2 and "--peer" in refused.output
