"""Nothing learned, nothing said: runs and calibrations that cannot be right must say so.

Own arms and logs: the two-arm torso of ``tests/data`` and UR5 logs simulated here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.pipeline import prepare_simulation
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.calibration.result_checks import measurement_noise
from adaptkin.exceptions import InvalidTask, NotIdentifiable
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

TORSO = Path(__file__).parents[1] / "data" / "test_two_arm_torso.urdf"


@pytest.fixture(scope="module")
def ur5_log():
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    rng = np.random.default_rng(2)
    true = parameters.apply(
        nominal, parameters.nominal + 1e-3 * rng.standard_normal(len(parameters))
    )
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
    times = jittered_times(10.0, 100.0, seed=3)
    q = excitation(times, np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), 1.0, seed=4)
    log = simulate_log(true, task, times, q, SensorModel(outliers=0), seed=5)
    return nominal, parameters, task, log


def test_window_integrals_alone_refuse_constant_offsets() -> None:
    nominal = Robot.from_urdf(TORSO)
    args = dict(frame="left_tool", joints="left_j1,left_j2,left_j3", duration=1.0)
    with pytest.raises(NotIdentifiable, match="nothing can be learned"):
        prepare_simulation(nominal, params=["waist.*"], paper_stack=True, **args)
    # the default (absolute points) learns them
    assert prepare_simulation(nominal, params=["waist.*"], **args).report.rank == 3


def test_window_integrals_alone_warn_about_what_they_cannot_learn() -> None:
    nominal = Robot.from_urdf(TORSO)
    setup = prepare_simulation(
        nominal, frame="left_tool", joints="left_j1,left_j2,left_j3", duration=1.0,
        paper_stack=True,
    )  # fmt: skip
    report = setup.report
    assert report.rank_differences < report.rank
    assert any(f"only {report.rank_differences} of the {report.rank}" in w for w in setup.warnings)
    assert (
        prepare_simulation(
            nominal, frame="left_tool", joints="left_j1,left_j2,left_j3", duration=1.0
        ).warnings
        == []
    )


def test_a_task_singular_everywhere_is_refused() -> None:
    nominal = Robot.from_urdf(get_robot("ur5").urdf_path)
    # three parallel joints: the tool cannot leave their plane, at any configuration
    joints = "shoulder_lift_joint,elbow_joint,wrist_1_joint"
    with pytest.raises(InvalidTask, match="singular at every configuration"):
        prepare_simulation(nominal, frame="tool0", joints=joints, duration=1.0)
    assert prepare_simulation(
        nominal, frame="tool0", joints="shoulder_pan_joint,shoulder_lift_joint,elbow_joint",
        duration=1.0,
    ).task.joints[0] == "shoulder_pan_joint"  # fmt: skip


def test_simulate_command_exits_non_zero_on_nothing_to_learn(tmp_path) -> None:
    result = CliRunner().invoke(
        main,
        ["simulate", "--urdf", str(TORSO), "--frame", "left_tool", "--joints",
         "left_j1,left_j2,left_j3", "--params", "waist.*", "--paper-stack", "--duration", "1",
         "--no-plots", "--out", str(tmp_path)],
    )  # fmt: skip
    assert result.exit_code != 0
    assert "drop --paper-stack" in result.output


def test_too_few_samples_are_refused(ur5_log) -> None:
    nominal, parameters, task, log = ur5_log
    few = MeasurementLog(log.t[:3], log.joints, log.q[:3], log.axes, log.x[:3])
    with pytest.raises(NotIdentifiable, match="too few to identify"):
        identify_from_log(nominal, parameters, task, few)


def test_a_moving_joint_left_out_is_warned_about_and_named(ur5_log, tmp_path) -> None:
    nominal, parameters, task, log = ur5_log
    good = identify_from_log(nominal, parameters, task, log)
    assert good.warnings == []
    joints = [j for j in task.joints if j != "wrist_2_joint"]
    partial = Task.create(nominal, "tool0", "x,y,z", joints, square=False)
    ident = identify_from_log(nominal, parameters, partial, log)
    assert any("wrist_2_joint" in w and "far above" in w for w in ident.warnings)
    assert ident.summary()["warnings"] == ident.warnings
    # the command says it, in its output and the report
    log.write(tmp_path / "log.csv")
    result = CliRunner().invoke(
        main,
        ["identify", "--urdf", str(get_robot("ur5").urdf_path), "--log", str(tmp_path / "log.csv"),
         "--frame", "tool0", "--joints", ",".join(joints), "--out", str(tmp_path / "out")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "## Warnings" in (tmp_path / "out" / "report.md").read_text()
    assert "warning: " in result.output and "wrist_2_joint" in result.output


def test_the_noise_estimate_finds_the_tracker_noise_on_a_slow_log() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 10.0, 5001)
    smooth = np.c_[np.sin(0.5 * t), np.cos(0.3 * t), 0.1 * t]
    noisy = smooth + rng.normal(0.0, 2e-4, size=smooth.shape)
    assert measurement_noise(noisy) == pytest.approx(2e-4, rel=0.1)


def test_a_log_in_a_tracker_frame_of_its_own_is_told_to_fit_the_base(ur5_log) -> None:
    nominal, parameters, task, log = ur5_log
    R = pin.rpy.rpyToMatrix(0.3, -0.2, 1.1)
    x = log.x.copy()
    x[:, :3] = log.x[:, :3] @ R.T + np.array([1.5, -0.4, 0.2])  # 1.1 rad turned, 1.5 m away
    moved = MeasurementLog(log.t, log.joints, log.q, log.axes, x)
    ident = identify_from_log(nominal, parameters, task, moved)
    (warning,) = [w for w in ident.warnings if "far above" in w]
    assert "a frame of their own" in warning and "--base" in warning
    # left alone when the frame is the URDF root's; a missing joint keeps its own cause
    joints = [j for j in task.joints if j != "wrist_2_joint"]
    partial = Task.create(nominal, "tool0", "x,y,z", joints, square=False)
    missing = identify_from_log(nominal, parameters, partial, log)
    assert not any("a frame of their own" in w for w in missing.warnings)
