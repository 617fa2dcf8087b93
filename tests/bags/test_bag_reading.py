"""Bags written by rosbags (ROS 1, ROS 2 sqlite3 and MCAP) read back to the streams written."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.exceptions import MissingExtra
from adaptkin.io.rosbag import parse_measurement, read_bag
from adaptkin.model.robot import Robot
from adaptkin.sim.simulated_bag import SimulatedRecording, write_bag
from bags.bag_cases import FORMATS, JOINTS

EPOCH_NS = 1_700_000_000 * 10**9


@pytest.mark.parametrize("storage", list(FORMATS))
def test_a_bag_reads_back_to_the_streams_written(
    storage: str, bags: dict, recording: SimulatedRecording, ur5: Robot
) -> None:
    message, child = FORMATS[storage]
    bag = read_bag(bags[storage], "/joint_states", "/tracker/pose", "position", child, ur5)
    joints, measurement = bag.joints, bag.measurement
    # names from the messages (reverse URDF order, a gripper joint the URDF lacks) matched
    assert joints.names == tuple(JOINTS)  # in the URDF's order
    assert any("gripper_finger_joint" in note for note in joints.notes)
    expected_ns = EPOCH_NS + np.round(recording.joint_times * 1e9).astype(np.int64)
    assert np.array_equal(joints.stamps, expected_ns)
    assert np.array_equal(joints.values, recording.joint_positions[:, len(JOINTS) - 1 :: -1])
    assert measurement.names == ("x", "y", "z")
    assert np.array_equal(measurement.values, recording.tracker_positions)
    expected_ns = EPOCH_NS + np.round(recording.tracker_times * 1e9).astype(np.int64)
    assert np.array_equal(measurement.stamps, expected_ns)
    assert measurement.frame_id == "base_link" and measurement.stamp_source == "header"
    assert bag.topics["/joint_states"] == "sensor_msgs/msg/JointState"


def test_a_transform_topic_reads_the_pose_as_a_rotation_vector(
    tmp_path: Path, recording: SimulatedRecording, ur5: Robot
) -> None:
    path = write_bag(tmp_path / "tf", recording, "mcap", "transform", child_frame="tool_marker")
    bag = read_bag(path, "/joint_states", "/tracker/pose", "pose", "/tool_marker", ur5, JOINTS)
    assert bag.joints.names == tuple(JOINTS)
    # joints asked for: those, in that order
    two = ["wrist_3_joint", "elbow_joint"]
    bag = read_bag(path, "/joint_states", "/tracker/pose", "pose", "tool_marker", ur5, two)
    assert bag.joints.names == tuple(two)
    message_order = list(recording.joint_names)
    columns = [message_order.index(j) for j in two]
    assert np.array_equal(bag.joints.values, recording.joint_positions[:, columns])
    assert bag.measurement.names == ("x", "y", "z", "rx", "ry", "rz")
    assert np.array_equal(bag.measurement.values[:, :3], recording.tracker_positions)
    expected = np.array([pin.log3(R) for R in recording.tracker_rotations])
    assert np.allclose(bag.measurement.values[:, 3:], expected, rtol=0, atol=1e-9)


def test_a_measurement_argument_names_topic_and_field() -> None:
    assert parse_measurement("/mocap/tool") == ("/mocap/tool", "position")
    assert parse_measurement("/mocap/tool:pose") == ("/mocap/tool", "pose")


def test_without_rosbags_reading_asks_for_the_extra(
    monkeypatch: pytest.MonkeyPatch, bags: dict, ur5: Robot
) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(MissingExtra, match=r"adaptkin\[ros\]"):
        read_bag(bags["mcap"], "/joint_states", "/tracker/pose", robot=ur5)


def test_zero_header_stamps_fall_back_to_the_record_times(tmp_path: Path, ur5: Robot) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    zero = T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](0, 0), "")
    path = tmp_path / "zero"
    with Writer(path, version=9) as writer:
        joints = writer.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=store
        )
        points = writer.add_connection("/p", "geometry_msgs/msg/PointStamped", typestore=store)
        for k in range(5):
            state = T["sensor_msgs/msg/JointState"](zero, ["elbow_joint"], np.array([0.1 * k]),
                                                    np.zeros(0), np.zeros(0))  # fmt: skip
            writer.write(joints, 10**9 + k * 10**7, store.serialize_cdr(state, joints.msgtype))
            stamp = T["builtin_interfaces/msg/Time"](1, k * 10**7 + 5)
            point = T["geometry_msgs/msg/PointStamped"](
                T["std_msgs/msg/Header"](stamp, "world"), T["geometry_msgs/msg/Point"](k, 0, 0)
            )
            writer.write(points, 2 * 10**9, store.serialize_cdr(point, points.msgtype))
    bag = read_bag(path, "/joint_states", "/p", robot=ur5)
    assert bag.joints.stamp_source == "bag" and any("zero" in n for n in bag.joints.notes)
    assert bag.joints.stamps.tolist() == [10**9 + k * 10**7 for k in range(5)]
    assert bag.measurement.stamp_source == "header"
    assert bag.measurement.stamps.tolist() == [10**9 + k * 10**7 + 5 for k in range(5)]
