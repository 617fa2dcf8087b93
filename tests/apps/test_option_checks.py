"""Options are checked before anything runs or prints, and errors name the option and value;
``--strict`` names the count and the first few, the rest in the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

JOINTS = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint"  # not all parallel: a rank-3 task
SIMULATE = ["simulate", "--robot", "ur5", "--axes", "x,y,z", "--joints", JOINTS, "--duration",
            "0.05", "--no-plots"]  # fmt: skip


def one_error_line(args: list[str]) -> str:
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    return lines[0]


def ur5_log(path: Path, moving: int) -> Path:
    """A UR5 log where only the first ``moving`` joints move (the rest held)."""
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    task = Task.create(robot, "tool0", "x,y,z", entry.joints, square=False)
    times = jittered_times(4.0, 50.0, seed=1)
    q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])
    q = excitation(times, q0, 0.8, seed=2)
    q[:, moving:] = q0[moving:]
    log = simulate_log(robot, task, times, q, SensorModel(outliers=0, dropout=0.0), seed=3)
    return log.write(path)


def test_a_window_of_minus_one_names_the_option_and_the_value(tmp_path):
    log = ur5_log(tmp_path / "log.csv", 6)
    entry = get_robot("ur5")
    result = CliRunner().invoke(
        main,
        ["identify", "--urdf", str(entry.urdf_path), "--log", str(log), "--frame", "tool0",
         "--joints", ",".join(entry.joints), "--window", "-1", "--out", str(tmp_path / "o")],
    )  # fmt: skip
    assert result.exit_code == 2
    error = result.output.strip().splitlines()[-1]
    assert "'--window'" in error and "-1" in error, result.output


def test_strict_names_the_count_and_the_first_few_and_writes_the_rest(tmp_path):
    log = ur5_log(tmp_path / "log.csv", 2)  # two joints move: most parameters undetermined
    entry = get_robot("ur5")
    out = tmp_path / "o"
    line = one_error_line(
        ["identify", "--urdf", str(entry.urdf_path), "--log", str(log), "--frame", "tool0",
         "--joints", ",".join(entry.joints), "--strict", "--out", str(out)]
    )  # fmt: skip
    assert len(line) < 500, line
    assert "--strict" in line and "more)" in line and "report.md" in line
    count = int(line.split("--strict: ")[1].split(" of ")[0])
    assert count > 5
    report = (out / "report.md").read_text()
    assert report.count("- `") >= count  # every undetermined parameter, with its hint
    assert not (out / "calibrated.urdf").exists()


def test_simulate_checks_bounds_and_out_before_printing_anything(tmp_path):
    line = one_error_line([*SIMULATE, "--bounds", "1:0", "--out", str(tmp_path / "o")])
    assert "--bounds" in line and "1:0" in line
    # bounds that do not hold the initial estimate: refused before the identifiability report
    line = one_error_line([*SIMULATE, "--bounds", "5:6", "--out", str(tmp_path / "o")])
    assert "--bounds" in line
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    line = one_error_line([*SIMULATE, "--out", str(blocker / "out")])
    assert "--out" in line


def test_window_and_record_rate_are_refused_where_they_do_not_apply(tmp_path):
    for option in ("--window", "--record-rate"):
        line = one_error_line(
            [*SIMULATE, "--model", "offsets", option, "0.5", "--out", str(tmp_path / "o")]
        )
        assert option in line and "translation model" in line


def test_perturb_angle_is_refused_on_the_translation_model(tmp_path):
    line = one_error_line([*SIMULATE, "--perturb-angle", "0.01", "--out", str(tmp_path / "o")])
    assert "--perturb-angle" in line and "--model full" in line, line
    assert not (tmp_path / "o").exists()


def test_online_parameters_is_refused_on_the_translation_model(tmp_path):
    line = one_error_line([*SIMULATE, "--online-parameters", "identifiable", "--out",
                           str(tmp_path / "o")])  # fmt: skip
    assert "--online-parameters" in line and "--model full" in line, line
    assert not (tmp_path / "o").exists()


def test_online_parameters_is_refused_on_accuracy_without_a_full_model_case(tmp_path):
    line = one_error_line(["accuracy", "--cases", "ur5_pose6", "--online-parameters", "all",
                           "--json", str(tmp_path / "a.json")])  # fmt: skip
    assert "--online-parameters" in line and "ur5_full" in line, line
    assert not (tmp_path / "a.json").exists()


def test_registration_postures_is_refused_without_the_base(tmp_path):
    line = one_error_line([*SIMULATE, "--model", "full", "--registration-postures", "0",
                           "--out", str(tmp_path / "o")])  # fmt: skip
    assert "--registration-postures" in line and "--base" in line, line
    assert not (tmp_path / "o").exists()
