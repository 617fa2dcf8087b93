r"""ROS recordings: joint states and a tracker's measurements read from a bag, each on its stamps.

Reads ROS 1 bags (``.bag``) and ROS 2 bags (a folder with ``metadata.yaml``, sqlite3 or MCAP
storage) with the pure-Python ``rosbags`` library (``pip install 'adaptkin[ros]'``; no ROS
install), through ``rosbags.highlevel.AnyReader``. ``rosbags`` is imported when a bag is read,
never at import time.

Two streams come out, each with its own time stamps (:class:`Stream`), nothing aligned yet
(:mod:`adaptkin.io.alignment` does that):

* **Joint states**, ``sensor_msgs/JointState``: the ``position`` of each named joint [rad]
  (prismatic: [m]). Names are those of the messages and are matched to the URDF's 1-DoF joints
  (columns in the URDF's order, or in the order asked for);
  names the URDF lacks (a gripper's fingers, say) are ignored and reported; a message that lacks
  one of the matched joints is skipped and counted.
* **Measurements** of the tracked point in the tracker's frame (the message's ``frame_id``):

  =================================  ===========================================================
  message type                       position [m] (and, with ``pose``, orientation)
  =================================  ===========================================================
  ``geometry_msgs/PoseStamped``      ``pose.position`` (``pose.orientation``)
  ``geometry_msgs/PointStamped``     ``point`` (no orientation)
  ``geometry_msgs/TransformStamped``  ``transform.translation`` (``transform.rotation``)
  ``tf2_msgs/TFMessage``             the transform whose ``child_frame_id`` is the child frame
  =================================  ===========================================================

  ``field`` ``"position"`` gives the axes ``x, y, z``; ``"pose"`` adds ``rx, ry, rz``, the
  orientation as a rotation vector [rad] (``log3`` of the quaternion's matrix), as in the CSV
  log of :mod:`adaptkin.io.logs`.

Stamps are the messages' ``header.stamp`` (the time the sensor sampled), in integer nanoseconds;
if every header stamp of a stream is zero (a publisher that does not fill it), the bag's record
times are used instead and the stream says so (:attr:`Stream.stamp_source`).

Every problem is a :class:`~adaptkin.exceptions.LogFormatError` naming what was found: a missing
topic (with the topics and types of the bag), a message type that is not supported, joint names
that match no URDF joint (both lists), a child frame not in the TF messages (the child frames
found).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, LogFormatError, MissingExtra
from adaptkin.model.robot import Robot

__all__ = [
    "FIELDS",
    "JOINT_STATE",
    "MEASUREMENT_TYPES",
    "BagRecording",
    "Stream",
    "parse_measurement",
    "read_bag",
]

#: The joint-state message type (rosbags spells ROS 1 and ROS 2 types alike).
JOINT_STATE = "sensor_msgs/msg/JointState"
#: Measurement message types read, and which fields each has.
MEASUREMENT_TYPES: dict[str, tuple[str, ...]] = {
    "geometry_msgs/msg/PoseStamped": ("position", "pose"),
    "geometry_msgs/msg/PointStamped": ("position",),
    "geometry_msgs/msg/TransformStamped": ("position", "pose"),
    "tf2_msgs/msg/TFMessage": ("position", "pose"),
}
#: ``field`` -> measured axes.
FIELDS = {"position": ("x", "y", "z"), "pose": ("x", "y", "z", "rx", "ry", "rz")}


@dataclass
class Stream:
    """One topic's samples on their own stamps (as recorded: unsorted, duplicates kept).

    Attributes:
        topic: The topic read.
        msgtype: Its message type, e.g. ``sensor_msgs/msg/JointState``.
        stamps: Stamps (K,) [ns], integers.
        names: Column names of ``values``: joint names, or axes ``x, y, z[, rx, ry, rz]``.
        values: Samples (K, n) [rad, m].
        frame_id: The messages' frame (the tracker frame of measurements), '' if none.
        stamp_source: ``"header"`` or ``"bag"`` (record times, when headers are all zero).
        skipped: Messages read but not used (lacking a joint, another child frame).
        notes: What the reader noticed (ignored joint names, skipped messages).
    """

    topic: str
    msgtype: str
    stamps: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    frame_id: str = ""
    stamp_source: str = "header"
    skipped: int = 0
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.stamps)


@dataclass
class BagRecording:
    """The two streams of a bag, unaligned (:func:`adaptkin.io.alignment.align`).

    Attributes:
        path: The bag (a ``.bag`` file or a ROS 2 bag folder).
        joints: The joint states, columns the matched URDF joints.
        measurement: The tracker's samples.
        topics: Every topic of the bag and its message type.
    """

    path: Path
    joints: Stream
    measurement: Stream
    topics: dict[str, str]


def parse_measurement(text: str) -> tuple[str, str]:
    """``"TOPIC[:FIELD]"`` -> ``(topic, field)``, field ``position`` by default.

    Raises:
        InvalidArgument: An unknown field (lists :data:`FIELDS`).
    """
    topic, _, name = text.partition(":")
    name = name or "position"
    if not topic or name not in FIELDS:
        raise InvalidArgument(
            "--measurement", f"expected TOPIC[:FIELD], FIELD one of {list(FIELDS)}; got {text!r}"
        )
    return topic, name


def _rosbags() -> tuple[Any, Any, Any]:
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise MissingExtra("reading ROS bags", "ros", "rosbags") from None
    return AnyReader, AnyReaderError, (Stores, get_typestore)


def _stamp(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _frame(name: str) -> str:
    return name.lstrip("/")


def _xyz(v: Any) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def _rotation_vector(quaternion: Any) -> list[float]:
    w, x, y, z = (
        float(quaternion.w),
        float(quaternion.x),
        float(quaternion.y),
        float(quaternion.z),
    )
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0:
        return [np.nan] * 3
    rotation = pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()
    return [float(v) for v in pin.log3(rotation)]


def _point_of(msg: Any, msgtype: str, child: str | None, pose: bool) -> list[tuple[Any, list]]:
    """``[(stamped message, values)]`` of one measurement message (TF: of the child frame)."""
    if msgtype == "geometry_msgs/msg/PointStamped":
        return [(msg, _xyz(msg.point))]
    if msgtype == "geometry_msgs/msg/PoseStamped":
        p, o = msg.pose.position, msg.pose.orientation
    else:
        items = msg.transforms if msgtype == "tf2_msgs/msg/TFMessage" else [msg]
        out = []
        for item in items:
            if child is not None and _frame(item.child_frame_id) != child:
                continue
            p, o = item.transform.translation, item.transform.rotation
            out.append((item, _xyz(p) + (_rotation_vector(o) if pose else [])))
        return out
    return [(msg, _xyz(p) + (_rotation_vector(o) if pose else []))]


def _topic_listing(topics: dict[str, str]) -> str:
    return ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"


def _connections(reader: Any, topic: str, topics: dict[str, str], path: Path) -> list:
    if topic not in topics:
        raise LogFormatError(
            str(path), [f"no topic {topic!r} in the bag; topics found: {_topic_listing(topics)}"]
        )
    return [c for c in reader.connections if c.topic == topic]


def _joint_stream(reader: Any, connections: list, path: Path, robot: Robot | None,
                  joints: Sequence[str] | None, topic: str) -> Stream:  # fmt: skip
    messages = []
    for connection, record, raw in reader.messages(connections=connections):
        msg = reader.deserialize(raw, connection.msgtype)
        messages.append((record, _stamp(msg), list(msg.name), np.asarray(msg.position, float)))
    if not messages:
        raise LogFormatError(str(path), [f"topic {topic!r} has no messages"])
    seen = list(dict.fromkeys(n for _, _, names, _ in messages for n in names))
    valid = robot.one_dof_joint_names if robot is not None else seen
    if joints is not None:
        wanted = list(joints)
        missing = [j for j in wanted if j not in seen]
        if missing:
            raise LogFormatError(
                str(path), [f"joints {missing} are not in {topic!r}; its joints: {seen}"]
            )
    else:  # in the URDF's order
        wanted = [n for n in valid if n in seen]
    unknown = [n for n in wanted if n not in valid]
    if not wanted or unknown:
        raise LogFormatError(
            str(path),
            [
                f"the joint names of {topic!r} match no joint of the URDF: "
                f"{unknown or seen}; URDF joints: {list(valid)}"
            ],
        )
    stamps, rows, skipped = [], [], 0
    for record, stamp, names, position in messages:
        index = {n: k for k, n in enumerate(names)}
        if any(j not in index or index[j] >= len(position) for j in wanted):
            skipped += 1
            continue
        rows.append(position[[index[j] for j in wanted]])
        stamps.append((record, stamp))
    if not rows:
        raise LogFormatError(str(path), [f"no message of {topic!r} has every joint {wanted}"])
    stream = _stream(topic, JOINT_STATE, stamps, tuple(wanted), np.array(rows), "", skipped)
    ignored = [n for n in seen if n not in wanted]
    if ignored:
        stream.notes.append(f"joints not in the URDF (or not asked for), ignored: {ignored}")
    if skipped:
        stream.notes.append(f"{skipped} messages lacked some of the joints {wanted}: skipped")
    return stream


def _stream(topic: str, msgtype: str, stamps: list[tuple[int, int]], names: tuple[str, ...],
            values: np.ndarray, frame_id: str, skipped: int) -> Stream:  # fmt: skip
    record = np.array([r for r, _ in stamps], dtype=np.int64)
    header = np.array([h for _, h in stamps], dtype=np.int64)
    if np.all(header == 0):
        return Stream(topic, msgtype, record, names, values, frame_id, "bag", skipped,
                      ["every header stamp is zero: the bag's record times are used"])  # fmt: skip
    return Stream(topic, msgtype, header, names, values, frame_id, "header", skipped)


def _measurement_stream(reader: Any, connections: list, path: Path, topic: str, name: str,
                        child: str | None) -> Stream:  # fmt: skip
    msgtype = connections[0].msgtype
    if msgtype not in MEASUREMENT_TYPES:
        raise LogFormatError(
            str(path),
            [
                f"topic {topic!r} has message type {msgtype}, which is not a measurement type; "
                f"supported: {', '.join(MEASUREMENT_TYPES)}"
            ],
        )
    if name not in MEASUREMENT_TYPES[msgtype]:
        raise InvalidArgument(
            "--measurement", f"{msgtype} has no {name!r}; fields: {MEASUREMENT_TYPES[msgtype]}"
        )
    if msgtype == "tf2_msgs/msg/TFMessage" and child is None:
        raise InvalidArgument("--child-frame", f"{topic!r} is a TF topic: name the child frame")
    child = None if child is None else _frame(child)
    stamps: list[tuple[int, int]] = []
    rows: list[list[float]] = []
    frames: Counter[str] = Counter()
    children: Counter[str] = Counter()
    skipped = 0
    for connection, record, raw in reader.messages(connections=connections):
        msg = reader.deserialize(raw, connection.msgtype)
        if hasattr(msg, "transforms"):
            children.update(_frame(t.child_frame_id) for t in msg.transforms)
        elif hasattr(msg, "child_frame_id"):
            children[_frame(msg.child_frame_id)] += 1
        found = _point_of(msg, msgtype, child, name == "pose")
        skipped += not found
        for stamped, values in found:
            stamps.append((record, _stamp(stamped)))
            rows.append(values)
            frames[_frame(stamped.header.frame_id)] += 1
    if not rows:
        problem = f"topic {topic!r} has no messages"
        if child is not None:
            problem = f"no transform to child frame {child!r} on {topic!r}; child frames found: "
            problem += ", ".join(sorted(children)) or "none"
        raise LogFormatError(str(path), [problem])
    frame_id = frames.most_common(1)[0][0]
    stream = _stream(topic, msgtype, stamps, FIELDS[name], np.array(rows), frame_id, skipped)
    if len(frames) > 1:
        stream.notes.append(f"measurements in several frames {dict(frames)}")
    if skipped:
        stream.notes.append(f"{skipped} messages without the child frame {child!r}: skipped")
    return stream


def read_bag(
    path: str | Path,
    joint_topic: str,
    measurement_topic: str,
    field: str = "position",
    child_frame: str | None = None,
    robot: Robot | None = None,
    joints: Sequence[str] | None = None,
) -> BagRecording:
    """Read the joint states and the measurements of a ROS 1 or ROS 2 bag (module docstring).

    Args:
        path: A ROS 1 ``.bag`` file, or a ROS 2 bag folder (sqlite3 or MCAP).
        joint_topic: The ``sensor_msgs/JointState`` topic, e.g. ``/joint_states``.
        measurement_topic: The tracker's topic (a type of :data:`MEASUREMENT_TYPES`).
        field: ``"position"`` or ``"pose"`` (:data:`FIELDS`).
        child_frame: The tracked frame, for ``TFMessage`` (required) or ``TransformStamped``
            (optional filter) topics.
        robot: The URDF's robot; joint names are matched to its 1-DoF joints.
        joints: The joints wanted, in this order (default: every message joint the robot has,
            in the URDF's order).

    Raises:
        MissingExtra: ``rosbags`` is not installed.
        LogFormatError: The bag cannot be read, a topic is missing, a type is not supported,
            no joint name matches the URDF, the child frame is not found.
        InvalidArgument: ``field`` does not exist for the topic's type.
    """
    AnyReader, AnyReaderError, (Stores, get_typestore) = _rosbags()
    path = Path(path)
    if field not in FIELDS:
        raise InvalidArgument("field", f"unknown field {field!r}; valid: {list(FIELDS)}")
    if not path.exists():
        raise LogFormatError(str(path), ["no such bag (a .bag file or a ROS 2 bag folder)"])
    default = get_typestore(Stores.ROS2_HUMBLE)
    try:
        with AnyReader([path], default_typestore=default) as reader:
            topics = {t: str(info.msgtype) for t, info in reader.topics.items()}
            joint_connections = _connections(reader, joint_topic, topics, path)
            if topics[joint_topic] != JOINT_STATE:
                raise LogFormatError(
                    str(path),
                    [f"topic {joint_topic!r} has type {topics[joint_topic]}, not {JOINT_STATE}"],
                )
            measurement_connections = _connections(reader, measurement_topic, topics, path)
            joint_stream = _joint_stream(
                reader, joint_connections, path, robot, joints, joint_topic
            )
            measurement = _measurement_stream(
                reader, measurement_connections, path, measurement_topic, field, child_frame
            )
    except AnyReaderError as error:
        raise LogFormatError(str(path), [f"not a readable ROS bag: {error}"]) from None
    return BagRecording(path, joint_stream, measurement, topics)
