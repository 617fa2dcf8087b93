"""Predicted accuracy (calibration/information.py) against seeded simulated calibrations."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.geometric_setup import perturbation
from adaptkin.arms.setup import chain_joints, load_robot, perturbed_robot
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import (
    analyse,
    chain_parameter_names,
    random_configurations,
)
from adaptkin.calibration.information import (
    GeometricJacobian,
    TranslationJacobian,
    fit_representatives,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import d_optimal_design
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task

NOISE = 1e-4


@pytest.fixture(scope="module")
def ur5():  # type: ignore[no-untyped-def]
    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    return robot, task


def test_translation_prediction_is_within_20_percent_of_seeded_batch_fits(ur5) -> None:  # type: ignore[no-untyped-def]
    robot, task = ur5
    selection = ParameterSet(robot, chain_parameter_names(robot, "tool0"))
    report = analyse(robot, selection, task)
    base = ParameterSet(robot, report.base_parameters)
    model = TranslationJacobian(robot, base, task)
    Q = random_configurations(robot, task, 12, seed=3)
    Q_held = random_configurations(robot, task, 100, seed=4)
    prediction = predict_accuracy(model, Q, NOISE, Q_held)
    assert prediction.determined and len(prediction.names) == len(base)
    reg, rows = model.regressor, model.rows
    A = np.concatenate([reg.evaluate(q).Y[rows] for q in Q])
    x_nom = np.concatenate([reg.evaluate(q).x_nominal[rows] for q in Q])
    held = [reg.evaluate(q) for q in Q_held]
    errors, deviations = [], []
    for seed in range(40):
        true_robot, phi_true = perturbed_robot(robot, selection, 0.005, seed)
        fid = true_robot.frame_id("tool0")
        x = np.concatenate([true_robot.frame_position(q, fid)[rows] for q in Q])
        x += np.random.default_rng(seed + 100).normal(0.0, NOISE, x.shape)
        delta = np.linalg.lstsq(A, x - x_nom, rcond=None)[0]
        predicted = np.array([k.x_nominal[rows] + k.Y[rows] @ delta for k in held])
        truth = np.array([true_robot.frame_position(q, fid)[rows] for q in Q_held])
        errors.append(np.sqrt(np.mean(np.sum((predicted - truth) ** 2, axis=1))))
        beta_true = report.base_values(phi_true, selection.nominal)
        deviations.append(base.nominal + delta - beta_true)
    measured = float(np.sqrt(np.mean(np.square(errors))))
    assert prediction.held_out_rms == pytest.approx(measured, rel=0.2)
    std = np.std(np.array(deviations), axis=0)
    assert np.all(np.abs(std / prediction.std - 1) < 0.35)  # 40 seeds: ~11 % per std


def test_full_model_prediction_is_within_20_percent_of_seeded_fits(ur5) -> None:  # type: ignore[no-untyped-def]
    robot, task = ur5
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", marker=True))
    model = GeometricJacobian(geometry)
    candidates = random_configurations(robot, task, 150, seed=5)
    Q_held = random_configurations(robot, task, 60, seed=6)
    A = model.jacobians(candidates)
    columns = structural_columns(A)
    design = d_optimal_design(information_blocks(A, columns, NOISE), 14)
    Q = candidates[design.indices]
    prediction = predict_accuracy(model, Q, NOISE, Q_held, columns)
    errors = []
    for seed in range(8):
        theta = perturbation(geometry, 0.005, 0.005, seed)
        x, _, _ = predict(geometry, theta, Q)
        x += np.random.default_rng(seed + 100).normal(0.0, NOISE, x.shape)
        fit = fit_geometry(geometry, Q, x, settings=FitSettings(outlier_threshold=None))
        errors.append(held_out_rms(geometry, fit.theta, theta, Q_held))
    measured = float(np.sqrt(np.mean(np.square(errors))))
    assert prediction.held_out_rms == pytest.approx(measured, rel=0.2)


def test_geometric_position_jacobian_matches_finite_differences(ur5) -> None:  # type: ignore[no-untyped-def]
    robot, task = ur5
    geometry = GeometricModel(
        robot, "tool0", preset_names(robot, "tool0", "offsets", base=True, marker=True)
    )
    theta = perturbation(geometry, 0.005, 0.005, 1)
    Q = random_configurations(robot, task, 3, seed=7)
    J = GeometricJacobian(geometry, theta).position_jacobians(Q)
    h = 1e-6
    for j in range(geometry.size):
        step = np.zeros(geometry.size)
        step[j] = h
        plus, _, _ = predict(geometry, theta + step, Q)
        minus, _, _ = predict(geometry, theta - step, Q)
        np.testing.assert_allclose(J[:, :, j], (plus - minus) / (2 * h), atol=1e-6)


def test_too_few_postures_leave_combinations_undetermined(ur5) -> None:  # type: ignore[no-untyped-def]
    robot, task = ur5
    selection = ParameterSet(robot, chain_parameter_names(robot, "tool0"))
    base = ParameterSet(robot, analyse(robot, selection, task).base_parameters)
    model = TranslationJacobian(robot, base, task)
    Q_held = random_configurations(robot, task, 20, seed=4)
    columns = np.arange(len(base))
    prediction = predict_accuracy(model, Q_held[:3], NOISE, Q_held, columns)
    assert not prediction.determined
    assert prediction.held_out_rms == np.inf
    assert prediction.to_dict()["held_out_rms_m"] is None
    with pytest.raises(InvalidArgument, match="noise_std"):
        predict_accuracy(model, Q_held, 0.0, Q_held, columns)


def test_a_plan_names_the_combinations_the_fit_estimates(ur5) -> None:  # type: ignore[no-untyped-def]
    # with the base and the marker unknown, base.x equals the first joint origin's x (and the
    # marker the tool frame's origin): the report names the ones fit_geometry moves, and the
    # predicted held-out error does not depend on the names
    robot, task = ur5
    names = preset_names(robot, "tool0", "full", base=True, marker=True)
    geometry = GeometricModel(robot, "tool0", names)
    model = GeometricJacobian(geometry)
    Q = random_configurations(robot, task, 30, seed=7)
    Q_held = random_configurations(robot, task, 60, seed=8)
    A = model.jacobians(Q)
    named = fit_representatives(model, A)
    plain = structural_columns(A)
    assert len(named) == len(plain) and set(named) != set(plain)
    reported = {geometry.names[k] for k in named}
    assert {"base.x", "base.y", "base.z", "marker.x", "marker.y", "marker.z"} <= reported
    assert not reported & {"world_joint.x", "world_joint.y", "world_joint.z"}
    x_nominal, _, _ = predict(geometry, np.zeros(len(names)), Q)  # the fit's own choice there
    fit = fit_geometry(geometry, Q, x_nominal, settings=FitSettings(outlier_threshold=None))
    assert sorted(fit.identified) == sorted(named.tolist())
    a = predict_accuracy(model, Q, NOISE, Q_held, named)
    b = predict_accuracy(model, Q, NOISE, Q_held, plain)
    assert a.held_out_rms == pytest.approx(b.held_out_rms, rel=1e-9)
    default = predict_accuracy(model, Q, NOISE, Q_held)  # named on design and held-out rows
    assert default.held_out_rms == pytest.approx(a.held_out_rms, rel=1e-9)
    assert {"base.x", "base.y", "base.z", "marker.x", "marker.y", "marker.z"} <= set(default.names)
