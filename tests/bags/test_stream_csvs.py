"""``adaptkin convert --joint-log J.csv --tracker-log T.csv``: the two files a session leaves
outside ROS (joint log on the robot's clock, tracker export in mm with quaternions on its own),
aligned as a bag's streams."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import read_log
from adaptkin.io.stream_csv import read_stream_csvs
from adaptkin.model.robot import Robot
from adaptkin.sim.simulated_bag import SimulatedRecording
from bags.bag_cases import JOINTS, LATENCY

UR5 = str(get_robot("ur5").urdf_path)


def write_csvs(folder: Path, recording: SimulatedRecording) -> tuple[Path, Path]:
    """The recording as a controller's joint log (every joint the messages name, a gripper the
    URDF lacks included) and a tracker export: frame number, mm, quaternion, a dropout row."""
    joints, tracker = folder / "joints.csv", folder / "tracker.csv"
    rows = [",".join(["t", *recording.joint_names])]
    for t, q in zip(recording.joint_times, recording.joint_positions, strict=True):
        rows.append(",".join(repr(float(v)) for v in (t, *q)))
    joints.write_text("\n".join(rows) + "\n")
    rows = ["time,frame,x,y,z,qx,qy,qz,qw"]
    for k, (t, x, R) in enumerate(zip(recording.tracker_times, recording.tracker_positions,
                                      recording.tracker_rotations, strict=True)):  # fmt: skip
        quat = pin.Quaternion(R).coeffs()  # x, y, z, w
        rows.append(",".join(repr(float(v)) for v in (t, k, *(x * 1e3), *quat)))
    rows.insert(10, f"{float(recording.tracker_times[8]) + 1e-4!r},-1,,,,,,,")  # a dropout
    tracker.write_text("\n".join(rows) + "\n")
    return joints, tracker


def test_two_csvs_on_two_clocks_give_the_log_a_perfect_alignment_would(
    tmp_path: Path, recording: SimulatedRecording, ur5: Robot
) -> None:
    joints, tracker = write_csvs(tmp_path, recording)
    out = tmp_path / "log.csv"
    result = CliRunner().invoke(main, [
        "convert", "--urdf", UR5, "--frame", "tool0", "--joints", ",".join(JOINTS),
        "--joint-log", str(joints), "--tracker-log", str(tracker), "--tracker-unit", "mm",
        "--out", str(out),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads(out.with_suffix(".alignment.json").read_text())
    assert abs(report["latency_s"] - LATENCY) < 1e-3 and report["latency_source"] == "estimated"
    log = read_log(out, robot=ur5)
    assert log.axes == ("x", "y", "z", "rx", "ry", "rz") and log.joints == tuple(JOINTS)
    # against the joints at the true times (recording.aligned), sample by sample: rows matched
    # by their measured position (unique), which the mm round trip keeps to 1e-12 m
    truth = recording.aligned
    distance = np.linalg.norm(log.x[:, None, :3] - truth.x[None, :, :], axis=2)
    match = np.argmin(distance, axis=1)
    assert np.max(distance[np.arange(len(log)), match]) < 1e-12
    assert len(set(match.tolist())) == len(log)
    origin = report["time_origin_ns"] * 1e-9
    assert np.max(np.abs(log.t + origin - truth.t[match])) < 1e-3  # the latency's error
    assert np.median(np.abs(log.q - truth.q[match])) < 1e-4  # joints interpolated there
    kept = len(recording.tracker_times)  # the dropout row is not a measurement
    assert report["measurements"] == kept
    assert (
        report["used"]
        == len(log)
        == kept - report["dropped_in_joint_gaps"] - report["dropped_outside_joint_stream"]
    )
    vectors = np.array([pin.log3(R) for R in recording.tracker_rotations[match]])
    np.testing.assert_allclose(log.x[:, 3:], vectors, atol=1e-9)  # quaternions read right
    notes = " | ".join(report["notes"])
    assert "ignored columns: gripper_finger_joint" in notes and "ignored columns: frame" in notes
    assert "1 rows without a measurement (dropouts) left out" in notes


def test_stream_csv_errors_name_what_is_wrong(tmp_path: Path, ur5: Robot) -> None:
    good = tmp_path / "j.csv"
    good.write_text("t,shoulder_pan_joint\n0,0\n1,0.1\n")
    tracker = tmp_path / "m.csv"
    tracker.write_text("t,x,y\n0,0,0\n1,0,0\n")
    with pytest.raises(LogFormatError, match="needs position columns x, y, z"):
        read_stream_csvs(good, tracker, ur5)
    tracker.write_text("when,x,y,z\n0,0,0,0\n1,0,0,0\n")
    with pytest.raises(LogFormatError, match="no time column: name one of t, time, stamp"):
        read_stream_csvs(good, tracker, ur5)
    tracker.write_text("t,x,y,z\n0,0,0,0\n1,0,0,0\n")
    with pytest.raises(InvalidArgument, match="unit"):
        read_stream_csvs(good, tracker, ur5, unit="cm")
    with pytest.raises(LogFormatError, match="joints elbow_joint not in the header"):
        read_stream_csvs(good, tracker, ur5, joints=["elbow_joint"])
    bad = tmp_path / "b.csv"
    bad.write_text("t,gripper\n0,0\n1,0\n")
    with pytest.raises(LogFormatError, match="no column is a URDF joint"):
        read_stream_csvs(bad, tracker, ur5)
    result = CliRunner().invoke(main, ["convert", "--urdf", UR5, "--joint-log", str(good),
                                       "--out", str(tmp_path / "o.csv")])  # fmt: skip
    assert result.exit_code == 2 and "give both --joint-log and --tracker-log" in result.output
    assert not (tmp_path / "o.csv").exists()
