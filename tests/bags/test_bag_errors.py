"""Bad bags and bad bag arguments: each a library error naming what was found."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from adaptkin.calibration.latency import align_recording
from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.alignment import timed_streams
from adaptkin.io.rosbag import read_bag
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import robot_path
from adaptkin.sim.simulated_bag import SimulatedRecording, write_bag


def test_a_missing_topic_lists_the_topics_found(bags: dict, ur5: Robot) -> None:
    with pytest.raises(
        LogFormatError,
        match=r"no topic '/mocap'.*/joint_states \(sensor_msgs/"
        r"msg/JointState\), /tracker/pose \(geometry_msgs/msg/PoseStamped\)",
    ):
        read_bag(bags["ros1"], "/joint_states", "/mocap", robot=ur5)
    with pytest.raises(LogFormatError, match=r"no topic '/joints'.*topics found"):
        read_bag(bags["mcap"], "/joints", "/tracker/pose", robot=ur5)


def test_a_message_type_that_is_not_a_measurement_is_named(tmp_path: Path, ur5: Robot) -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    String = store.types["std_msgs/msg/String"]
    path = tmp_path / "chatter"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        writer.write(connection, 1, store.serialize_cdr(String("hi"), "std_msgs/msg/String"))
    with pytest.raises(LogFormatError, match=r"'/chatter' has type std_msgs/msg/String, not "):
        read_bag(path, "/chatter", "/chatter", robot=ur5)


def test_joint_states_are_not_a_measurement_type(bags: dict, ur5: Robot) -> None:
    with pytest.raises(
        LogFormatError,
        match=r"sensor_msgs/msg/JointState, which is not a "
        r"measurement type; supported: geometry_msgs/msg/PoseStamped",
    ):
        read_bag(bags["mcap"], "/joint_states", "/joint_states", robot=ur5)


def test_joint_names_matching_no_urdf_joint_list_both(bags: dict) -> None:
    planar = Robot.from_urdf(robot_path("planar_2link"))
    with pytest.raises(
        LogFormatError,
        match=r"match no joint of the URDF: \['wrist_3_joint'.*"
        r"'gripper_finger_joint'\]; URDF joints: \['joint1', 'joint2'\]",
    ):
        read_bag(bags["ros1"], "/joint_states", "/tracker/pose", robot=planar)


def test_joints_asked_for_that_the_messages_lack_are_named(bags: dict, ur5: Robot) -> None:
    with pytest.raises(LogFormatError, match=r"joints \['elbow'\] are not in '/joint_states'"):
        read_bag(bags["ros1"], "/joint_states", "/tracker/pose", robot=ur5, joints=["elbow"])


def test_a_child_frame_not_in_the_tf_messages_lists_those_found(bags: dict, ur5: Robot) -> None:
    with pytest.raises(LogFormatError, match=r"child frame 'tool'.*found: marker, other_marker"):
        read_bag(bags["sqlite3"], "/joint_states", "/tracker/pose", child_frame="tool", robot=ur5)
    with pytest.raises(InvalidArgument, match="child-frame"):
        read_bag(bags["sqlite3"], "/joint_states", "/tracker/pose", robot=ur5)


def test_a_field_the_type_lacks_is_an_argument_error(bags: dict, ur5: Robot) -> None:
    with pytest.raises(InvalidArgument, match=r"PointStamped has no 'pose'"):
        read_bag(bags["mcap"], "/joint_states", "/tracker/pose", "pose", robot=ur5)


def test_a_missing_or_unreadable_bag_is_named(tmp_path: Path, ur5: Robot) -> None:
    with pytest.raises(LogFormatError, match="no such bag"):
        read_bag(tmp_path / "none.bag", "/joint_states", "/tracker/pose", robot=ur5)
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag")
    with pytest.raises(LogFormatError, match="not a readable ROS bag"):
        read_bag(junk, "/joint_states", "/tracker/pose", robot=ur5)


def test_streams_without_overlap_in_time_are_an_error(
    tmp_path: Path, recording: SimulatedRecording, ur5: Robot
) -> None:
    late = replace(recording, tracker_times=recording.tracker_times + 100.0)
    path = write_bag(tmp_path / "late", late, "mcap", "point")
    streams = timed_streams(read_bag(path, "/joint_states", "/tracker/pose", robot=ur5), ur5)
    for latency in (None, 0.0):
        with pytest.raises(
            LogFormatError,
            match=r"no overlap in time: joint states "
            r"'/joint_states' cover 1700000000\.000-17000000(19|20)\.\d+ s, measurements "
            r"'/tracker/pose' 1700000100\.\d+",
        ):
            align_recording(ur5, "tool0", streams, latency)
