"""Alignment on streams built by hand: unwrapping, repeated and out-of-order stamps, gaps."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.alignment import JointInterpolator, align, timed_streams
from adaptkin.io.rosbag import BagRecording, Stream
from adaptkin.model.robot import Robot

CONTINUOUS = """<?xml version="1.0"?>
<robot name="turntable">
  <link name="base"/><link name="table"/><link name="arm"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="table"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="table"/><child link="arm"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def turntable(tmp_path_factory: pytest.TempPathFactory) -> Robot:
    path = tmp_path_factory.mktemp("urdf") / "turntable.urdf"
    path.write_text(CONTINUOUS)
    return Robot.from_urdf(path)


def recording(t_joint_ns, q, t_meas_ns, x) -> BagRecording:
    joints = Stream("/joint_states", "sensor_msgs/msg/JointState", np.asarray(t_joint_ns),
                    ("spin", "lift"), np.asarray(q, float))  # fmt: skip
    measurement = Stream("/tracker", "geometry_msgs/msg/PointStamped", np.asarray(t_meas_ns),
                         ("x", "y", "z"), np.asarray(x, float), "world")  # fmt: skip
    return BagRecording(Path("hand.bag"), joints, measurement, {})


def test_a_continuous_joint_is_unwrapped_before_interpolation(turntable: Robot) -> None:
    # the table turns through +-pi: 3.1 then -3.1 (= 3.183 unwrapped)
    t = np.array([0, 1, 2, 3]) * 10**8
    q = [[3.0, 0.0], [3.1, 0.0], [-3.1, 0.0], [-3.0, 0.0]]
    streams = timed_streams(recording(t, q, [1.5 * 10**8], [[0, 0, 0]]), turntable)
    log, _ = align(streams, 0.0)
    assert abs(log.q[0, 0] - np.pi) < 0.01  # not 0, the long way round
    assert log.q[0, 1] == 0.0


def test_a_revolute_joint_is_not_unwrapped() -> None:
    t = np.array([0.0, 1.0, 2.0])
    q = np.array([[3.1], [-3.1], [-3.0]])
    interpolate = JointInterpolator(t, q, np.array([False]), np.zeros(0, int), "linear")
    assert np.isclose(interpolate(np.array([0.5]))[0][0, 0], 0.0)


def test_repeated_and_out_of_order_stamps_are_counted(turntable: Robot) -> None:
    t = np.array([0, 2, 1, 2, 3, 4]) * 10**7
    q = np.zeros((6, 2))
    streams = timed_streams(recording(t, q, [2 * 10**7, 2 * 10**7], np.zeros((2, 3))), turntable)
    assert streams.joint_quality.duplicates == 1 and streams.joint_quality.reordered == 1
    assert streams.joint_quality.samples == 5
    assert streams.measurement_quality.duplicates == 1


def test_measurements_in_a_joint_gap_or_outside_are_dropped_and_counted(turntable: Robot) -> None:
    t_joint = np.concatenate([np.arange(0, 100), np.arange(200, 300)]) * 10**7  # 1 s gap at 1 s
    q = np.zeros((200, 2))
    t_meas = np.array([50, 150, 250, 350]) * 10**7  # 0.5 s ok, 1.5 s in the gap, 3.5 s outside
    streams = timed_streams(recording(t_joint, q, t_meas, np.zeros((4, 3))), turntable)
    assert np.allclose(streams.joint_quality.gaps, [(0.99, 2.0)])
    log, alignment = align(streams, 0.0)
    assert (alignment.used, alignment.dropped_in_gaps, alignment.dropped_outside) == (2, 1, 1)
    assert np.allclose(log.t, [0.5, 2.5])
    assert alignment.kept.tolist() == [True, False, True, False]
    assert any("1 gaps" in line for line in alignment.lines())


def test_no_overlap_in_time_is_an_error_naming_both_spans(turntable: Robot) -> None:
    t_joint = np.arange(0, 100) * 10**7
    streams = timed_streams(
        recording(t_joint, np.zeros((100, 2)), [50 * 10**9], [[0, 0, 0]]), turntable
    )
    with pytest.raises(LogFormatError, match=r"no overlap in time.*0\.000-0\.990 s.*50\.000"):
        align(streams, 0.0)


def test_bad_alignment_arguments_are_errors(turntable: Robot) -> None:
    rec = recording([0, 10**7], np.zeros((2, 2)), [0], [[0, 0, 0]])
    with pytest.raises(InvalidArgument, match="gap_periods"):
        timed_streams(rec, turntable, gap_periods=0.5)
    with pytest.raises(InvalidArgument, match="interpolation"):
        timed_streams(rec, turntable, method="quadratic")
    with pytest.raises(InvalidArgument, match="latency"):
        align(timed_streams(rec, turntable), float("nan"))


def test_the_package_and_its_commands_import_without_rosbags() -> None:
    code = (
        "import sys, adaptkin, adaptkin.apps.cli, adaptkin.io.rosbag, adaptkin.io.alignment, "
        "adaptkin.calibration.latency, adaptkin.sim.simulated_bag; "
        "assert not [m for m in sys.modules if m.startswith('rosbags')], 'rosbags imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
