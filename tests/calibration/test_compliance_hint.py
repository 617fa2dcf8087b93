"""The score test for gravity compliances on a rigid fit (adaptkin.calibration.compliance_hint):
calibrated under a rigid truth (its p-values uniform over seeded noise draws), it finds the
compliances of a compliant truth and estimates them at one step, and identify_geometry says so
in its warnings only when the model has no compliances."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.compliance_hint import compliance_hint, compliance_test
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

FRAME = "tool0"
TRUE = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4}  # [rad/Nm]
PLAIN = FitSettings(outlier_threshold=None)


@pytest.fixture(scope="module")
def ur5():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    compliant = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True, True))
    rigid = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True))
    rng = np.random.default_rng(21)
    theta = np.zeros(compliant.size)
    for k, p in enumerate(compliant.parameters):
        theta[k] = 0.0 if p.kind == "compliance" else rng.normal(0.0, 2e-3)
    q = rng.uniform(-np.pi, np.pi, (60, robot.model.nq))
    rigid_x, _, _ = predict(compliant, theta, q)
    for joint, value in TRUE.items():
        theta[compliant.names.index(f"{joint}.compliance")] = value
    x, _, _ = predict(compliant, theta, q)
    return robot, rigid, q, rigid_x, x


def test_under_a_rigid_truth_the_p_values_are_uniform_and_nothing_is_suggested(ur5) -> None:
    _, rigid, q, x, _ = ur5
    p_values, drops, rests, sigma, draws = [], [], [], 1e-4, 60
    for seed in range(draws):
        noisy = x + np.random.default_rng(seed).normal(0.0, sigma, x.shape)
        fit = fit_geometry(rigid, q, noisy, settings=PLAIN)
        test = compliance_test(rigid, fit, q, noisy)
        assert test is not None and test.dof[0] >= 2
        assert compliance_hint(test) is None
        p_values.append(test.p_value)
        K = len(q)  # the sums of squares, from the RMS before and after the step
        drops.append(K * (test.rms[0] ** 2 - test.rms[1] ** 2) / sigma**2)
        rests.append(K * test.rms[1] ** 2 / sigma**2)
    # the two sums are chi-square with the stated degrees of freedom (the noise is known):
    # their means within 4.5 standard deviations, sqrt(2 dof / draws)
    k, rest_dof = test.dof
    assert abs(np.mean(drops) - k) < 4.5 * np.sqrt(2 * k / draws)
    assert abs(np.mean(rests) - rest_dof) < 4.5 * np.sqrt(2 * rest_dof / draws)
    # and so Fisher's F: the p-values uniform
    assert stats.kstest(p_values, "uniform").pvalue > 1e-3
    assert min(p_values) > 1e-3


def test_a_compliant_truth_is_found_and_its_compliances_estimated_at_one_step(ur5) -> None:
    _, rigid, q, _, x = ur5
    noisy = x + np.random.default_rng(5).normal(0.0, 1e-4, x.shape)
    fit = fit_geometry(rigid, q, noisy, settings=PLAIN)
    test = compliance_test(rigid, fit, q, noisy)
    assert test is not None and test.p_value < 1e-12 and test.gain > 0.5
    assert test.rms[0] == pytest.approx(fit.rms, rel=1e-9)  # the fit's own RMS
    for joint, value in TRUE.items():
        k = test.joints.index(joint)
        assert test.step[k] == pytest.approx(value, rel=0.05)
        assert abs(test.step[k] - value) < 4 * test.std[k]
    hint = compliance_hint(test)
    assert hint is not None and "--compliance" in hint
    largest = sorted(test.joints, key=lambda j: -test.effect[test.joints.index(j)])[:2]
    assert set(largest) == set(TRUE) and all(j in hint for j in TRUE)
    # a smaller gain than asked for, or a stricter level, keeps it quiet
    assert compliance_hint(test, min_gain=0.99) is None
    assert compliance_hint(test, level=test.p_value / 2) is None


def test_identify_suggests_compliances_only_for_a_rigid_model(ur5, tmp_path) -> None:
    robot, _, q, _, x = ur5
    noisy = x + np.random.default_rng(6).normal(0.0, 1e-4, x.shape)
    log = MeasurementLog(np.arange(len(q), dtype=float), tuple(robot.model.names[1:]), q,
                         ("x", "y", "z"), noisy)  # fmt: skip
    rigid = identify_geometry(robot, FRAME, log, "full", prior_scales=(None,), compare=False)
    assert rigid.compliance_test is not None
    assert any("--compliance" in w for w in rigid.warnings)
    rigid.write(tmp_path)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["compliance_score_test"]["p_value"] == rigid.compliance_test.p_value
    compliant = identify_geometry(robot, FRAME, log, "full", prior_scales=(None,),
                                  compare=False, compliance=True)  # fmt: skip
    assert compliant.compliance_test is None
    assert not any("--compliance" in w for w in compliant.warnings)


def test_identify_sessions_tests_compliances_shared_by_the_sessions(ur5) -> None:
    """Two sessions in two tracker frames of the compliant arm: the rigid pooled fit says so,
    and its one-step compliances (shared) are the true ones; the compliant fit does not."""
    from adaptkin.calibration.session_identification import identify_sessions

    robot, _, q, _, x = ur5
    names = preset_names(robot, FRAME, "full", True, True, True)
    compliant = GeometricModel(robot, FRAME, names)
    theta = np.zeros(compliant.size)
    for joint, value in TRUE.items():
        theta[compliant.names.index(f"{joint}.compliance")] = value
    moved = theta.copy()
    for k, p in enumerate(compliant.parameters):
        if p.kind == "base":
            moved[k] = 0.3 if p.axis < 3 else 0.2
    rng = np.random.default_rng(8)
    second, _, _ = predict(compliant, moved, q[30:])
    joints = tuple(robot.model.names[1:])
    logs = [
        MeasurementLog(np.arange(30.0), joints, q[:30], ("x", "y", "z"),
                       x[:30] + rng.normal(0.0, 1e-4, (30, 3))),
        MeasurementLog(np.arange(30.0), joints, q[30:], ("x", "y", "z"),
                       second + rng.normal(0.0, 1e-4, (30, 3))),
    ]  # fmt: skip
    rigid = identify_sessions(robot, FRAME, logs, ["a", "b"], "full", prior_scales=(None,),
                              compare=False)  # fmt: skip
    test = rigid.compliance_test
    assert test is not None and test.p_value < 1e-12
    assert any("--compliance" in w for w in rigid.warnings)
    assert rigid.summary()["compliance_score_test"]["dof"] == list(test.dof)
    # one Gauss-Newton step from the rigid optimum (which absorbed part of the deflection into
    # the geometry and the two base poses, 6 mm of residual): within four standard deviations
    for joint, value in TRUE.items():
        k = test.joints.index(joint)
        assert abs(test.step[k] - value) < 4 * test.std[k]
    lift = test.joints.index("shoulder_lift_joint")
    assert test.std[lift] < 0.1 * abs(TRUE["shoulder_lift_joint"])  # determined, not noise
    fitted = identify_sessions(robot, FRAME, logs, ["a", "b"], "full", prior_scales=(None,),
                               compare=False, compliance=True)  # fmt: skip
    assert fitted.compliance_test is None
    assert not any("--compliance" in w for w in fitted.warnings)


def test_no_test_without_masses(tmp_path) -> None:
    link = '<link name="{0}"/>'
    joint = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
             '<origin xyz="{3}"/><axis xyz="0 1 0"/>'
             '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')  # fmt: skip
    urdf = tmp_path / "massless.urdf"
    urdf.write_text(
        '<robot name="massless">' + "".join(link.format(n) for n in ("base", "a", "b"))
        + joint.format("j1", "base", "a", "0 0 0.3") + joint.format("j2", "a", "b", "0.4 0 0")
        + "</robot>"
    )  # fmt: skip
    robot = Robot.from_urdf(urdf)
    geometry = GeometricModel(robot, "b", preset_names(robot, "b", "offsets", True, True))
    q = np.random.default_rng(0).uniform(-2, 2, (20, 2))
    x, _, _ = predict(geometry, np.zeros(geometry.size), q)
    fit = fit_geometry(geometry, q, x, settings=PLAIN)
    assert compliance_test(geometry, fit, q, x) is None
