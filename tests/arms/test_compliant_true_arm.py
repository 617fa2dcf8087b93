"""A simulated true arm that yields under gravity (``simulate --true-compliance``): the tracker
measures it at the deflected joints, the held-out score is against it, and the batch fit with
compliances recovers them from the run's log while the rigid model cannot."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.apps.simulate_full import parse_true_compliance
from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.geometric_pipeline import GeometricSimulation, simulate_geometry
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import read_log
from adaptkin.model.robot import Robot

FRAME = "tool0"
#: Stiffnesses of 2500, 4000 and 10 000 Nm/rad (the shoulder's ~50 Nm: ~20 mrad).
TRUE = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4, "wrist_1_joint": -1e-4}


@pytest.fixture(scope="module")
def nominal() -> Robot:
    return Robot.from_urdf(get_robot("ur5").urdf_path)


@pytest.fixture(scope="module")
def simulation(nominal, tmp_path_factory) -> tuple[GeometricSimulation, object]:
    out = tmp_path_factory.mktemp("compliant")
    sim = simulate_geometry(nominal, FRAME, "x,y,z,rx,ry,rz", None, "full", base=True,
                            marker=True, duration=3.0, rate=250.0, batch=False,
                            true_compliance=TRUE)  # fmt: skip
    sim.write(out)
    return sim, out


def by_hand(nominal: Robot, q: np.ndarray) -> np.ndarray:
    """``q + c tau_g(q)`` with Pinocchio's gravity torques of the nominal URDF."""
    model = nominal.model
    data = model.createData()
    tau = pin.computeGeneralizedGravity(model, data, q)
    out = q.copy()
    for joint, c in TRUE.items():
        j = model.joints[model.getJointId(joint)]
        out[j.idx_q] += c * tau[j.idx_v]
    return out


def test_the_tracker_measures_the_true_arm_at_its_deflected_joints(nominal, simulation):
    sim, _ = simulation
    experiment, run = sim.experiment, sim.run
    rigid = experiment.geometry.linearize(experiment.theta_true)
    assert experiment.true_geometry is not experiment.geometry
    assert experiment.true_geometry.names == experiment.geometry.names
    for k in (0, len(run.q) // 2, len(run.q) - 1):  # noise-free: the record is the truth
        deflected = rigid.evaluate(by_hand(nominal, run.q[k]))
        np.testing.assert_allclose(run.x[k], deflected.x, atol=1e-12)
        np.testing.assert_allclose(run.R[k], deflected.R, atol=1e-12)
        assert np.linalg.norm(run.x[k] - rigid.evaluate(run.q[k]).x) > 1e-3  # mm, not round-off


def test_the_held_out_score_is_against_the_deflecting_arm(simulation):
    sim, _ = simulation
    experiment, Q = sim.experiment, sim.held_out_q
    theta = sim.run.theta_final
    truth = experiment.true_geometry
    against = held_out_rms(experiment.geometry, theta, experiment.theta_true, Q, truth)
    rigid = held_out_rms(experiment.geometry, theta, experiment.theta_true, Q)
    assert sim.held_out["online"] == pytest.approx(against, rel=1e-12)
    assert abs(against - rigid) > 1e-4
    assert sim.summary["true_compliance_rad_per_Nm"] == TRUE
    assert any("yields under gravity" in x for x in sim.lines())
    line = next(x for x in sim.lines() if "does not estimate all of them" in x)
    assert "--compliance" in line and "--base --marker" in line and "--frame tool0" in line


def test_identify_on_the_run_recovers_the_compliances_the_rigid_model_cannot(nominal, simulation):
    sim, out = simulation
    log = read_log(out / "run.npz", robot=nominal)
    ident = identify_geometry(nominal, FRAME, log, prior_scales=(None,), compare=False,
                              compliance=True)  # fmt: skip
    fitted = ident.geometry.compliance_values(ident.fit.theta)
    for joint, c in TRUE.items():
        assert fitted[joint] == pytest.approx(c, rel=1e-6)
    assert ident.fit.rms < 1e-9
    truth = sim.experiment.true_geometry
    x_fit = ident.geometry.linearize(ident.fit.theta).evaluate_many(sim.held_out_q)[0]
    x_true = truth.linearize(sim.experiment.theta_true).evaluate_many(sim.held_out_q)[0]
    assert np.sqrt(np.mean(np.sum((x_fit - x_true) ** 2, axis=1))) < 1e-8  # held out, m
    rigid = identify_geometry(nominal, FRAME, log, prior_scales=(None,), compare=False)
    assert rigid.fit.rms > 1e-5  # 0.01 mm the geometry cannot absorb


def test_parse_true_compliance(nominal):
    every = parse_true_compliance("-1e-4", nominal, FRAME)
    assert every == dict.fromkeys(
        ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
         "wrist_2_joint", "wrist_3_joint"], -1e-4)  # fmt: skip
    assert parse_true_compliance("elbow_joint=-2e-4, wrist_1_joint=1e-5", nominal, FRAME) == {
        "elbow_joint": -2e-4, "wrist_1_joint": 1e-5}  # fmt: skip
    assert parse_true_compliance(None, nominal, FRAME) == {}
    for bad in ("stiff", "elbow_joint=", "=1e-4", "elbow_joint=nan"):
        with pytest.raises(InvalidArgument, match="--true-compliance"):
            parse_true_compliance(bad, nominal, FRAME)


def test_the_command_line(tmp_path):
    runner = CliRunner()
    common = ["simulate", "--robot", "ur5", "--duration", "1", "--rate", "100", "--no-plots"]
    result = runner.invoke(main, [*common, "--model", "full", "--true-compliance",
                                  "elbow_joint=-2.5e-4", "--out", str(tmp_path / "a")])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "yields under gravity (elbow_joint -0.25 mrad/Nm)" in result.output
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["true_compliance_rad_per_Nm"] == {"elbow_joint": -2.5e-4}
    result = runner.invoke(main, [*common, "--model", "full", "--true-compliance",
                                  "base_link=1e-4", "--out", str(tmp_path / "b")])  # fmt: skip
    assert result.exit_code != 0
    assert "'base_link' is not a revolute joint of the chain" in result.output
    assert "elbow_joint" in result.output  # the valid ones named
    result = runner.invoke(main, [*common, "--true-compliance", "1e-4",
                                  "--out", str(tmp_path / "c")])  # fmt: skip
    assert result.exit_code != 0
    assert "--true-compliance" in result.output and "--model full" in result.output
    result = runner.invoke(main, [*common, "--compliance", "--out", str(tmp_path / "d")])
    assert result.exit_code != 0
    assert "--compliance" in result.output and "--model full" in result.output
    result = runner.invoke(main, [*common, "--model", "full", "--compliance", "--true-compliance",
                                  "elbow_joint=-2.5e-4", "--out", str(tmp_path / "e")])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "online estimate of the compliances (mrad/Nm): elbow_joint" in result.output
    frames = json.loads((tmp_path / "e" / "frames.json").read_text())
    assert "elbow_joint" in frames["compliance"]["rad_per_Nm"]
