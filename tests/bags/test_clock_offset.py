"""A tracker export on a clock of its own (hours off the joint log's), found from the marker's
speed (``--clock-offset auto``), and the refusals when the speeds cannot say."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.calibration.clock_offset import estimate_clock_offset
from adaptkin.calibration.latency import align_recording
from adaptkin.exceptions import NotIdentifiable
from adaptkin.io.alignment import timed_streams
from adaptkin.io.logs import read_log
from adaptkin.io.rosbag import BagRecording, Stream
from adaptkin.model.robot import Robot
from adaptkin.sim.simulated_bag import SimulatedRecording
from bags.bag_cases import JOINTS, LATENCY
from bags.test_stream_csvs import UR5, write_csvs

OFFSET = 3600.25  # [s] the tracker's clock ahead of the robot's
TRACKER = pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.1, 1.9), np.array([1.2, -0.7, 0.4]))


def moved(recording: SimulatedRecording) -> SimulatedRecording:
    """The same recording with the tracker on its own clock and in a frame of its own."""
    from dataclasses import replace

    x = recording.tracker_positions @ TRACKER.rotation.T + TRACKER.translation
    R = np.einsum("ab,kbc->kac", TRACKER.rotation, recording.tracker_rotations)
    return replace(recording, tracker_times=recording.tracker_times + OFFSET,
                   tracker_positions=x, tracker_rotations=R)  # fmt: skip


def convert(tmp_path: Path, joints: Path, tracker: Path, *extra: str):
    out = tmp_path / "log.csv"
    result = CliRunner().invoke(main, [
        "convert", "--urdf", UR5, "--frame", "tool0", "--joints", ",".join(JOINTS),
        "--joint-log", str(joints), "--tracker-log", str(tracker), "--tracker-unit", "mm",
        "--out", str(out), *extra,
    ])  # fmt: skip
    return result, out


def test_an_hour_between_the_clocks_is_found_from_the_speeds(
    tmp_path: Path, recording: SimulatedRecording, ur5: Robot
) -> None:
    joints, tracker = write_csvs(tmp_path, moved(recording))
    refused, _ = convert(tmp_path, joints, tracker)
    assert refused.exit_code == 2 and "no overlap in time" in refused.output
    assert "--clock-offset auto" in refused.output
    result, out = convert(tmp_path, joints, tracker, "--clock-offset", "auto")
    assert result.exit_code == 0, result.output
    report = json.loads(out.with_suffix(".alignment.json").read_text())
    assert abs(report["latency_s"] - (OFFSET + LATENCY)) < 1e-3
    clock = report["latency_search"]["clock_offset"]
    assert clock["source"] == "estimated" and clock["correlation"] > 0.95
    assert abs(clock["offset_s"] - (OFFSET + LATENCY)) <= 2 * clock["resolution_s"]
    assert "clock offset + latency 3600.28" in result.output
    # the same log as with both on one clock, up to the latency's error
    (tmp_path / "one_clock").mkdir()
    same, reference = convert(tmp_path / "one_clock",
                              *write_csvs(tmp_path / "one_clock", recording))  # fmt: skip
    assert same.exit_code == 0, same.output
    a, b = read_log(out, robot=ur5), read_log(reference, robot=ur5)
    assert len(a) == len(b)
    assert np.median(np.abs(a.q - b.q)) < 1e-5
    # a fixed offset and latency give it too
    fixed, out2 = convert(tmp_path, joints, tracker, "--clock-offset", str(OFFSET),
                          "--latency", str(LATENCY))  # fmt: skip
    assert fixed.exit_code == 0, fixed.output
    assert json.loads(out2.with_suffix(".alignment.json").read_text())["latency_s"] == (
        OFFSET + LATENCY
    )
    bad, _ = convert(tmp_path, joints, tracker, "--clock-offset", "soon")
    assert bad.exit_code == 2 and "--clock-offset" in bad.output and "'soon'" in bad.output


def recording_of(robot: Robot, q_of_t, tracker_times: np.ndarray, joint_times: np.ndarray):
    """A BagRecording of the UR5 tool0 point: joints sampled at ``joint_times``, the tracker at
    ``tracker_times + OFFSET`` (positions of the motion ``q_of_t`` at ``tracker_times``)."""
    q = np.array([q_of_t(t) for t in joint_times])
    fid = robot.frame_id("tool0")
    full = robot.configurations(JOINTS, np.array([q_of_t(t) for t in tracker_times]))
    x = np.array([robot.frame_position(c, fid) for c in full])
    ns = 1_000_000_000
    joints = Stream("j", "csv", (joint_times * ns).astype(np.int64), tuple(JOINTS), q)
    measured = Stream("m", "csv", ((tracker_times + OFFSET) * ns).astype(np.int64),
                      ("x", "y", "z"), x)  # fmt: skip
    return timed_streams(BagRecording(Path("made.csv"), joints, measured, {}), robot)


def swing(seed: int, period: float | None = None):
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.1, 0.4, (6, 2)) if period is None else np.array([[1, 2]] * 6) / period
    phase = rng.uniform(0, 2 * np.pi, (6, 2))
    return lambda t: (
        0.6 * np.sin(2 * np.pi * f * t + phase).sum(axis=1)
        + np.array([0.0, -1.2, 1.4, -1.6, -1.5, 0.0])
    )


def test_the_offset_of_made_streams_is_found_and_applied(ur5: Robot) -> None:
    motion = swing(1)
    streams = recording_of(ur5, motion, np.arange(2.0, 18.0, 1 / 60), np.arange(0, 20, 0.005))
    found = estimate_clock_offset(ur5, "tool0", streams)
    assert abs(found.offset - OFFSET) <= found.resolution and found.correlation > 0.99
    log, alignment = align_recording(ur5, "tool0", streams, clock_offset="auto")
    assert abs(alignment.latency - OFFSET) < 1e-4
    np.testing.assert_allclose(log.q, [motion(t) for t in log.t], atol=1e-5)


def test_a_tracker_of_another_motion_is_refused(ur5: Robot) -> None:
    joints_of, tracker_of = swing(1), swing(2)
    times = np.arange(2.0, 18.0, 1 / 60)
    streams = recording_of(ur5, joints_of, times, np.arange(0, 20, 0.005))
    other = recording_of(ur5, tracker_of, times, np.arange(0, 20, 0.005))
    mixed = timed_streams(BagRecording(Path("made.csv"), streams.recording.joints,
                                       other.recording.measurement, {}), ur5)  # fmt: skip
    with pytest.raises(NotIdentifiable, match="matches the joint log's at no clock offset"):
        estimate_clock_offset(ur5, "tool0", mixed)


def test_a_motion_repeated_exactly_is_ambiguous(ur5: Robot) -> None:
    motion = swing(3, period=4.0)  # every joint repeats every 4 s
    streams = recording_of(ur5, motion, np.arange(8.0, 20.0, 1 / 60), np.arange(0, 30, 0.005))
    with pytest.raises(NotIdentifiable, match="ambiguous") as error:
        estimate_clock_offset(ur5, "tool0", streams)
    assert "--clock-offset S" in str(error.value.hint)
