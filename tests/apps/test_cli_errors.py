"""Bad command-line input gives a one-line adaptkin error and exit status 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.sim.presets import robot_path

PLANAR = str(robot_path("planar_2link"))
PLANAR_TASK = ["--urdf", PLANAR, "--frame", "ee_link", "--axes", "x,y", "--joints", "joint1,joint2"]


def moving_log(path: Path, measured: bool = True) -> Path:
    """A short 2-link log whose joints move (positions from the nominal URDF)."""
    from adaptkin import Robot

    robot = Robot.from_urdf(PLANAR)
    lines = ["t,joint1,joint2,x,y"]
    for t in np.arange(0.0, 3.0, 0.01):
        q = np.array([np.sin(t), np.cos(1.3 * t)])
        x = robot.frame_position(q, "ee_link")
        cells = f"{float(x[0])!r},{float(x[1])!r}" if measured else ","
        lines.append(f"{float(t)!r},{float(q[0])!r},{float(q[1])!r},{cells}")
    path.write_text("\n".join(lines) + "\n")
    return path


def invoke(args: list[str]):
    result = CliRunner().invoke(main, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    return lines[0]


def test_identify_reports_an_undecodable_log(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    log.write_bytes(b"t,joint1\n\xff\xfe\x00garbage\n")
    line = invoke(["identify", *PLANAR_TASK, "--log", str(log), "--out", str(tmp_path / "o")])
    assert "LogFormatError" in line and "log.csv" in line


def test_identify_reports_a_held_out_log_without_measurements(tmp_path: Path) -> None:
    log = moving_log(tmp_path / "log.csv")
    held_out = moving_log(tmp_path / "held_out.csv", measured=False)
    line = invoke(
        [
            "identify",
            *PLANAR_TASK,
            "--log",
            str(log),
            "--validate",
            str(held_out),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert "held_out.csv" in line and "measurement" in line


def test_an_output_folder_that_cannot_be_made_is_reported(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    log = moving_log(tmp_path / "log.csv")
    line = invoke(["identify", *PLANAR_TASK, "--log", str(log), "--out", str(blocker / "out")])
    assert "--out" in line and str(blocker) in line
    line = invoke(["paper", "--duration", "0.05", "--no-plots", "--out", str(blocker / "out")])
    assert "--out" in line


def test_identifiability_needs_at_least_one_sample() -> None:
    line = invoke(["identifiability", "--robot", "ur5", "--samples", "0"])
    assert "samples" in line and ">= 1" in line


def test_simulate_without_a_robot_says_what_to_give(tmp_path: Path) -> None:
    line = invoke(["simulate", "--out", str(tmp_path / "o"), "--duration", "0.1"])
    assert "--robot" in line and "--urdf" in line and "not both" not in line


def test_a_true_urdf_without_the_selected_joints_is_reported(tmp_path: Path) -> None:
    other = tmp_path / "other.urdf"
    other.write_text(
        '<robot name="other"><link name="base_link"/><link name="ee_link"/>'
        '<joint name="only" type="revolute"><parent link="base_link"/><child link="ee_link"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>"
    )
    line = invoke(
        [
            "simulate",
            *PLANAR_TASK,
            "--params",
            "joint2.x,ee_joint.x",
            "--true-urdf",
            str(other),
            "--duration",
            "0.1",
            "--no-plots",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert "joint2" in line and "only" in line


@pytest.mark.parametrize("content", [b"<robot name='x'><link name='a'/>", b"\xff\xfe not xml"])
def test_a_malformed_urdf_is_one_line(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_bytes(content)
    line = invoke(["identifiability", "--urdf", str(bad)])
    assert "URDFError" in line and "bad.urdf" in line


def test_identify_takes_the_logs_joint_columns_when_joints_are_not_given(tmp_path: Path) -> None:
    log = moving_log(tmp_path / "log.csv")
    task = ["--urdf", PLANAR, "--frame", "ee_link", "--axes", "x,y"]
    result = CliRunner().invoke(main, ["identify", *task, "--log", str(log), "--out",
                                       str(tmp_path / "o")])  # fmt: skip
    assert result.exit_code == 0, result.output
    import json

    assert json.loads((tmp_path / "o" / "results.json").read_text())["joints"] == [
        "joint1", "joint2"
    ]  # fmt: skip
    foreign = tmp_path / "foreign.csv"
    foreign.write_text(log.read_text().replace("joint1,joint2", "a1,a2", 1))
    line = invoke(["identify", *task, "--log", str(foreign), "--out", str(tmp_path / "p")])
    assert "--joints" in line and "names no joint of the URDF" in line and "a1,a2" in line
