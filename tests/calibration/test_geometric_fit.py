"""Batch calibration of the full geometric model on simulated postures."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict, registration
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

SCALES = {"translation": 5e-3, "rotation": 5e-3, "offset": 1e-2, "base": 0.05, "marker": 0.02}


@pytest.fixture(scope="module")
def ur5_full():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    names = preset_names(robot, "tool0", "full", base=True, marker=True)
    geometry = GeometricModel(robot, "tool0", names)
    rng = np.random.default_rng(0)
    theta_true = np.array([rng.normal(0, SCALES[p.kind]) for p in geometry.parameters])
    return robot, geometry, theta_true


def postures(robot, count, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (count, robot.model.nq))


def held_out_rms(geometry, theta_a, theta_b, Q):
    xa, _, _ = predict(geometry, theta_a, Q)
    xb, _, _ = predict(geometry, theta_b, Q)
    return float(np.sqrt(np.mean(np.sum((xa - xb) ** 2, axis=1))))


def test_noise_free_postures_give_the_exact_model_and_the_expected_rank(ur5_full):
    robot, geometry, theta_true = ur5_full
    Q = postures(robot, 150, 1)
    x, _, _ = predict(geometry, theta_true, Q)
    fit = fit_geometry(geometry, Q, x)
    # 4 R + 2 P + 3 (positions, Everett et al.): 6 revolute joints, with base and a marker off
    # the last joint's axis; at the nominal marker (on the axis) one direction fewer
    assert len(fit.identified) == 27 and sorted(fit.fitted) == sorted(fit.identified)
    assert fit.rms < 1e-12
    assert held_out_rms(geometry, fit.theta, theta_true, postures(robot, 300, 2)) < 1e-12
    # every dependent column is reported with what it moves with, and none of them moved
    assert set(fit.combinations) <= set(fit.dependent) and fit.combinations
    joints = [k for k in fit.dependent if geometry.parameters[k].kind not in ("base", "marker")]
    assert joints and np.all(fit.theta[joints] == 0.0) and set(fit.fitted) == set(fit.identified)


def test_the_reported_uncertainty_matches_the_error_with_noise(ur5_full):
    robot, geometry, theta_true = ur5_full
    Q = postures(robot, 200, 3)
    x, _, Y = predict(geometry, theta_true, Q)
    noisy = x + np.random.default_rng(4).normal(0.0, 1e-4, x.shape)
    fit = fit_geometry(geometry, Q, noisy)
    assert abs(fit.sigma - 1e-4) < 2e-5
    # with noise too, what the data do not determine (e.g. an origin rotation about a joint's
    # own axis beside the joint's offset) stays exactly at the start
    joints = [k for k in fit.dependent if geometry.parameters[k].kind not in ("base", "marker")]
    assert np.all(fit.theta[joints] == 0.0) and fit.iterations < 20
    # the prediction error on new postures is the propagated covariance, within 2x
    Q_new = postures(robot, 300, 5)
    _, _, Y_new = predict(geometry, fit.theta, Q_new)
    predicted = np.sqrt(np.mean([np.trace(y[:3] @ fit.cov @ y[:3].T) for y in Y_new]))
    measured = held_out_rms(geometry, fit.theta, theta_true, Q_new)
    assert 0.5 < measured / predicted < 2.0


def test_registration_recovers_a_rigid_transform():
    rng = np.random.default_rng(6)
    T = pin.SE3(pin.exp3(rng.normal(0, 1, 3)), rng.normal(0, 2, 3))
    points = rng.normal(0, 0.5, (30, 3))
    found = registration(points, points @ T.rotation.T + T.translation)
    np.testing.assert_allclose(found.homogeneous, T.homogeneous, atol=1e-12)


def test_a_glitch_is_rejected_and_priors_keep_unobserved_directions_at_nominal(ur5_full):
    robot, geometry, theta_true = ur5_full
    Q = postures(robot, 120, 7)
    x, _, _ = predict(geometry, theta_true, Q)
    noisy = x + np.random.default_rng(8).normal(0.0, 1e-4, x.shape)
    noisy[10] += [0.02, 0.0, -0.01]  # a tracker glitch of 2 cm
    fit = fit_geometry(geometry, Q, noisy)
    assert not fit.keep[10] and fit.keep.sum() >= 115
    priors = fit_geometry(geometry, Q, noisy, settings=FitSettings(priors={"rotation": 1e-9}))
    rotations = [k for k, p in enumerate(geometry.parameters) if p.kind == "rotation"]
    assert np.max(np.abs(priors.theta[rotations])) < 1e-6
    # the data determine them worse than that prior: held at it, and reported
    assert priors.weak and {geometry.parameters[k].kind for k in priors.weak} == {"rotation"}
    assert min(priors.weak.values()) > 1.0
