"""Identification on arms of example-robot-data, calibrated-URDF export, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner
from lxml import etree

from adaptkin.apps.cli import main
from adaptkin.arms.excitation import reachable_excitation, sigma_min_along
from adaptkin.arms.setup import (
    arm_experiment,
    default_joints,
    export_urdf,
    load_robot,
    perturbed_robot,
    validate_setup,
)
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.exceptions import InvalidTask, RobotNotFound
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.starts import active_limits

FIXTURE = Path(__file__).parents[1] / "data" / "test_mimic_gripper.urdf"

# (robot, axes, active joints): a 6-D pose task on a 6-joint arm, the Panda in 3-D, a UR10 in 3-D
CASES = {
    "ur5_pose": ("ur5", "x,y,z,rx,ry,rz", None),
    "panda_position": ("panda", "x,y,z", "panda_joint1,panda_joint2,panda_joint4"),
    "ur10_position": ("ur10", "x,y,z", "shoulder_pan_joint,shoulder_lift_joint,elbow_joint"),
}


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    return pin.integrate(robot.model, robot.neutral(), rng.uniform(-1, 1, robot.model.nv))


@pytest.mark.parametrize("case", sorted(CASES))
def test_identification_converges_from_5_mm_perturbation(case: str) -> None:
    name, axes, joints = CASES[case]
    setup = arm_experiment(
        load_robot(name), axes=axes, joints=joints, perturb=0.005, seed=1, duration=6.0, rate=500
    )
    result = setup.run()
    assert setup.report.rank < len(setup.selection)  # some parameters are kept at nominal
    assert np.abs(result.phi_final - setup.beta_true).max() < 1e-5
    report = validate_setup(setup, result.phi_final)
    assert report.max_nominal_mm > 1.0
    assert report.max_calibrated_mm < 0.01
    assert result.lambda_min[-1] > 0  # the reduced stack is rich
    assert np.nanmin(result.sigma_min) > 0.05  # the excitation kept away from singularities


def test_with_0_1_mm_noise_calibration_beats_nominal() -> None:
    setup = arm_experiment(
        load_robot("ur5"), axes="x,y,z,rx,ry,rz", seed=2, duration=6.0, rate=500, noise_std=1e-4
    )
    result = setup.run()
    report = validate_setup(setup, result.phi_final)
    assert report.rms_calibrated_mm < report.rms_nominal_mm


def test_perturbation_is_reproducible_and_touches_every_parameter() -> None:
    robot = load_robot("panda")
    parameters = ParameterSet(robot, chain_parameter_names(robot, "panda_hand"))
    one, phi_one = perturbed_robot(robot, parameters, 0.005, seed=3)
    _, phi_two = perturbed_robot(robot, parameters, 0.005, seed=3)
    np.testing.assert_array_equal(phi_one, phi_two)
    assert np.all(phi_one != parameters.nominal)
    np.testing.assert_allclose(parameters.read(one.model), phi_one, atol=1e-12)


def test_true_and_calibrated_urdf_load_back_to_their_models(tmp_path: Path) -> None:
    setup = arm_experiment(load_robot("ur5"), axes="x,y,z,rx,ry,rz", duration=1.0, rate=100)
    beta = setup.beta_true + 1e-4
    true_back = Robot.from_urdf(setup.write_true_urdf(tmp_path / "true.urdf"))
    calibrated_back = Robot.from_urdf(setup.write_calibrated_urdf(beta, tmp_path / "cal.urdf"))
    calibrated = setup.calibrated_robot(beta)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = random_q(setup.nominal, rng)
        np.testing.assert_allclose(
            true_back.frame_position(q, "tool0"),
            setup.true_robot.frame_position(q, "tool0"),
            atol=1e-9,
        )
        np.testing.assert_allclose(
            calibrated_back.frame_position(q, "tool0"),
            calibrated.frame_position(q, "tool0"),
            atol=1e-9,
        )


def test_export_round_trip_with_mimic_and_package_meshes(tmp_path: Path) -> None:
    robot = Robot.from_urdf(FIXTURE)
    parameters = ParameterSet(robot, chain_parameter_names(robot, "tool"))
    rng = np.random.default_rng(4)
    phi = parameters.nominal + 0.005 * rng.standard_normal(len(parameters))
    path = export_urdf(robot, parameters, phi, tmp_path / "calibrated.urdf")
    back, expected = Robot.from_urdf(path), parameters.apply(robot, phi)
    for _ in range(20):
        q = random_q(robot, rng)
        np.testing.assert_allclose(
            back.frame_position(q, "tool"), expected.frame_position(q, "tool"), atol=1e-9
        )
    root = etree.parse(str(path)).getroot()
    assert root.find("joint[@name='finger_joint2']/mimic").get("joint") == "finger_joint1"
    meshes = [m.get("filename") for m in root.iter("mesh")]
    original = [m.get("filename") for m in etree.parse(str(FIXTURE)).getroot().iter("mesh")]
    assert meshes == original and all(m.startswith("package://") for m in meshes)
    from adaptkin.arms.catalogue import get_robot

    dirs = [str(d) for d in get_robot("panda").package_dirs]
    pin.buildModelsFromUrdf(str(path), dirs)  # meshes resolve


def test_reachable_excitation_stays_in_limits_and_well_conditioned() -> None:
    robot = load_robot("panda")
    setup = arm_experiment(
        robot, joints="panda_joint1,panda_joint2,panda_joint4", duration=1.0, rate=100
    )
    task = setup.task
    start = task.active(task.q_locked)
    trajectory = reachable_excitation(robot, setup.parameters, task, start, duration=8.0)
    lower, upper = active_limits(robot, task)
    q = np.array([trajectory.joint_sample(t)[0] for t in np.linspace(0, 8, 400)])
    assert np.all(q >= lower) and np.all(q <= upper)
    J0 = setup.experiment.controller().regressor.evaluate(task.q_locked).J_nominal
    assert sigma_min_along(trajectory, 8.0).min() >= 0.3 * np.linalg.svd(J0)[1][-1]


def test_default_joints_take_a_subset_of_a_longer_chain_and_refuse_a_shorter_one() -> None:
    panda = load_robot("panda")
    joints = default_joints(panda, "panda_hand", ("x", "y", "z"))
    assert len(joints) == 3 and all(j.startswith("panda_joint") for j in joints)
    with pytest.raises(InvalidTask, match="use at most 2 axes"):
        default_joints(load_robot("double_pendulum"), "link2", ("x", "y", "z"))


def test_cli_simulate_robot_writes_calibrated_and_true_urdf(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = CliRunner().invoke(
        main,
        [
            "simulate",
            "--robot",
            "ur5",
            "--axes",
            "x,y,z,rx,ry,rz",
            "--duration",
            "2",
            "--rate",
            "200",
            "--out",
            str(out),
            "--no-plots",
        ],
    )
    assert result.exit_code == 0, result.output
    for name in ("run.npz", "calibrated.urdf", "true.urdf", "validation.json"):
        assert (out / name).is_file()
    validation = json.loads((out / "validation.json").read_text())
    rms = validation["position_rms_mm"]
    assert rms["calibrated"] < rms["nominal"]
    assert "kept at nominal" in result.output


def test_cli_robots_and_identifiability() -> None:
    runner = CliRunner()
    listing = runner.invoke(main, ["robots"])
    assert listing.exit_code == 0 and "panda_hand" in listing.output
    report = runner.invoke(
        main,
        [
            "identifiability",
            "--robot",
            "panda",
            "--joints",
            ",".join(f"panda_joint{k}" for k in range(1, 8)),
            "--json",
        ],
    )
    assert report.exit_code == 0, report.output
    assert json.loads(report.output)["rank"] == 17
    unknown = runner.invoke(main, ["identifiability", "--robot", "nope"])
    assert unknown.exit_code != 0 and "ur5" in unknown.output


def test_unknown_robot_lists_valid_names() -> None:
    with pytest.raises(RobotNotFound, match="panda"):
        load_robot("nope")


def test_cli_simulate_information_sum_averages_noise_better_than_the_stack(tmp_path: Path) -> None:
    """Seeded UR5 6-D run with 0.1 mm noise: summing every sample beats the 30-point stack."""
    rms = {}
    for information in ("stack", "sum"):
        out = tmp_path / information
        args = ["simulate", "--robot", "ur5", "--axes", "x,y,z,rx,ry,rz", "--noise", "1e-4",
                "--duration", "6", "--rate", "500", "--information", information,
                "--out", str(out), "--no-plots"]  # fmt: skip
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 0, result.output
        validation = json.loads((out / "validation.json").read_text())
        rms[information] = validation["position_rms_mm"]["calibrated"]
        summary = json.loads((out / "prediction.json").read_text())
        assert summary["measured_held_out_rms_m"] * 1e3 == pytest.approx(rms[information])
        assert 0 < summary["predicted_held_out_rms_m"] < 1e-3
    assert rms["sum"] < 0.5 * rms["stack"]
    assert rms["sum"] < 0.1
