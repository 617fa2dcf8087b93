r"""Simulated ROS recordings: the bag a robot and a tracker on two clocks would record.

:func:`simulate_recording` moves a (simulated) true arm through the multi-sine excitation of
:mod:`adaptkin.sim.simulated_log` and samples two streams, each on its own jittered times:

* **joint states** at ``joint_rate`` [Hz], stamped on the robot's clock, except in the stretch
  ``dropped`` [s] (the joint-state publisher stalled: no message), each message listing the
  joints in reverse URDF order plus ``extra_joints`` that the URDF lacks (a gripper, say);
* **tracker samples** at ``tracker_rate`` [Hz] of the true task-frame position, corrupted by the
  :class:`~adaptkin.sim.simulated_log.SensorModel` (dropouts: no message), and its orientation
  ``R exp3(n)``, ``n ~ N(0, orientation_noise^2 I)`` [rad] (written as the quaternion of pose and
  transform messages), **stamped late by
  ``latency``** [s]: the sample of the arm at time ``t`` carries the stamp ``t + latency``.

Its :attr:`SimulatedRecording.aligned` is the CSV log of the same tracker samples with the
joints at the true times (what a perfect alignment would give). :func:`write_bag` writes the
streams to a ROS 1 bag, or a ROS 2 bag in sqlite3 or MCAP storage, with ``rosbags``
(``pip install 'adaptkin[ros]'``, imported when writing), as ``sensor_msgs/JointState`` and
one of ``geometry_msgs/PointStamped``, ``PoseStamped``, ``TransformStamped`` or
``tf2_msgs/TFMessage``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, MissingExtra
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

__all__ = ["STORAGES", "SimulatedRecording", "simulate_recording", "write_bag"]

#: Bag formats :func:`write_bag` writes.
STORAGES = ("ros1", "sqlite3", "mcap")
#: Message types :func:`write_bag` writes measurements as.
_TYPES = {
    "point": "geometry_msgs/msg/PointStamped",
    "pose": "geometry_msgs/msg/PoseStamped",
    "transform": "geometry_msgs/msg/TransformStamped",
    "tf": "tf2_msgs/msg/TFMessage",
}
_TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


@dataclass
class SimulatedRecording:
    """Two streams on their stamps (module docstring).

    Attributes:
        joint_times: Joint-state stamps (J,) [s] on the robot's clock.
        joint_names: Names in the messages (reverse URDF order, then the extra joints).
        joint_positions: (J, len(joint_names)) [rad]; extra joints at zero.
        tracker_times: Tracker stamps (M,) [s]: true time + latency.
        tracker_positions: Measured positions (M, 3) [m] in the URDF root frame.
        tracker_rotations: Measured orientations (M, 3, 3) of the task frame in the root frame.
        latency: The stamps' delay [s].
        aligned: The same measurements with the joints at the true times (a CSV log).
    """

    joint_times: np.ndarray
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    tracker_times: np.ndarray
    tracker_positions: np.ndarray
    tracker_rotations: np.ndarray
    latency: float
    aligned: MeasurementLog


def simulate_recording(
    true_robot: Robot,
    task: Task,
    q0: Sequence[float],
    amplitude: float,
    duration: float = 20.0,
    joint_rate: float = 200.0,
    tracker_rate: float = 60.0,
    latency: float = 0.037,
    dropped: tuple[float, float] | None = (8.0, 8.5),
    sensor: SensorModel | None = None,
    extra_joints: Sequence[str] = ("gripper_finger_joint",),
    orientation_noise: float = 1e-3,
    seed: int = 0,
) -> SimulatedRecording:
    """Simulate both streams (module docstring); times start at 0 [s] on each clock.

    Args:
        true_robot: The simulated real arm.
        task: Frame, axes ``x, y, z`` and the moving joints.
        q0, amplitude: Centre (n,) [rad] and amplitude [rad] of the excitation.
        duration: [s].
        joint_rate, tracker_rate: Mean rates [Hz] (intervals jittered by 20 %).
        latency: Delay of the tracker's stamps [s].
        dropped: ``(start, end)`` [s] without joint states, or None.
        sensor: Tracker noise, dropouts and glitches.
        extra_joints: Names in the joint messages that the URDF lacks.
        orientation_noise: Standard deviation of the orientation's noise per axis [rad].
        seed: Seed of the excitation, the times and the corruption.
    """
    if not (joint_rate > 0 and tracker_rate > 0 and np.isfinite(latency)):
        raise InvalidArgument("joint_rate", "need rates > 0 [Hz] and a finite latency [s]")
    tj = jittered_times(duration, joint_rate, seed=seed)
    if dropped is not None:
        tj = tj[(tj < dropped[0]) | (tj > dropped[1])]
    centre = np.asarray(q0, dtype=float)
    qj = excitation(tj, centre, amplitude, seed=seed)
    # the tracker samples the arm at its own times, starting a little after the robot
    tm = 0.25 + jittered_times(duration - 0.5, tracker_rate, seed=seed + 1)
    qm = excitation(tm, centre, amplitude, seed=seed)
    log = simulate_log(true_robot, task, tm, qm, sensor, seed=seed + 2)
    kept = log.measured
    aligned = MeasurementLog(tm[kept], task.joints, qm[kept], task.axes, log.x[kept])
    noise = np.random.default_rng(seed + 3).normal(0.0, orientation_noise, (int(kept.sum()), 3))
    rotations = np.array([
        true_robot.frame_pose(task.configuration(q), task.frame).rotation @ pin.exp3(n)
        for q, n in zip(qm[kept], noise, strict=True)
    ])  # fmt: skip
    names = (*reversed(task.joints), *extra_joints)
    positions = np.concatenate([qj[:, ::-1], np.zeros((len(tj), len(extra_joints)))], axis=1)
    return SimulatedRecording(tj, names, positions, tm[kept] + latency, log.x[kept], rotations,
                              latency, aligned)  # fmt: skip


def _rosbags() -> Any:
    try:
        import rosbags.rosbag1
        import rosbags.rosbag2
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError:
        raise MissingExtra("writing ROS bags", "ros", "rosbags") from None
    return rosbags, Stores, get_types_from_msg, get_typestore


def write_bag(
    path: str | Path,
    recording: SimulatedRecording,
    storage: str = "mcap",
    message: str = "pose",
    joint_topic: str = "/joint_states",
    measurement_topic: str = "/tracker/pose",
    frame_id: str = "base_link",
    child_frame: str = "marker",
    epoch: float = 1.7e9,
) -> Path:
    """Write ``recording`` as a bag; stamps are ``epoch`` + the recording's times [s] (each
    rounded to the nanosecond).

    Args:
        path: The ``.bag`` file (``ros1``) or the ROS 2 bag folder to create (must not exist).
        storage: One of :data:`STORAGES`.
        message: ``point``, ``pose``, ``transform`` or ``tf`` (the measurement's type).
        joint_topic, measurement_topic: Topic names.
        frame_id: The measurements' frame.
        child_frame: The transform's child frame (``transform``, ``tf``).
        epoch: Start of both clocks [s since 1970].

    Raises:
        InvalidArgument: Unknown storage or message.
        MissingExtra: ``rosbags`` is not installed.
    """
    if storage not in STORAGES or message not in _TYPES:
        raise InvalidArgument("storage", f"storage in {STORAGES}, message in {list(_TYPES)}")
    rosbags, Stores, get_types_from_msg, get_typestore = _rosbags()
    ros1 = storage == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if _TYPES["tf"] not in store.types:
        store.register(get_types_from_msg(_TF_MSG, _TYPES["tf"]))
    T = store.types
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr

    epoch_ns = int(round(epoch * 1e9))

    def stamp_ns(seconds: float) -> int:
        return epoch_ns + int(round(seconds * 1e9))

    def header(seconds: float, frame: str) -> Any:
        ns = stamp_ns(seconds)
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        Header = T["std_msgs/msg/Header"]
        return Header(seq=0, stamp=stamp, frame_id=frame) if ros1 else Header(stamp, frame)

    def measurement(seconds: float, p: np.ndarray, R: np.ndarray) -> Any:
        head = header(seconds, frame_id)
        point = T["geometry_msgs/msg/Point"](*p)
        if message == "point":
            return T[_TYPES["point"]](head, point)
        q = pin.Quaternion(R)
        rotation = T["geometry_msgs/msg/Quaternion"](q.x, q.y, q.z, q.w)
        if message == "pose":
            return T[_TYPES["pose"]](head, T["geometry_msgs/msg/Pose"](point, rotation))
        transform = T["geometry_msgs/msg/Transform"](T["geometry_msgs/msg/Vector3"](*p), rotation)
        stamped = T[_TYPES["transform"]](head, child_frame, transform)
        if message == "transform":
            return stamped
        other = T[_TYPES["transform"]](head, "other_marker", transform)
        return T[_TYPES["tf"]]([other, stamped])

    path = Path(path)
    if ros1:
        writer: Any = rosbags.rosbag1.Writer(path)
    else:
        plugin = rosbags.rosbag2.StoragePlugin
        writer = rosbags.rosbag2.Writer(
            path, version=9, storage_plugin=plugin.MCAP if storage == "mcap" else plugin.SQLITE3
        )
    JointState = T["sensor_msgs/msg/JointState"]
    messages: list[tuple[float, int, Any]] = []
    for t, q in zip(recording.joint_times, recording.joint_positions, strict=True):
        msg = JointState(header(t, ""), list(recording.joint_names), q.astype(float),
                         np.zeros(0), np.zeros(0))  # fmt: skip
        messages.append((t + 0.002, 0, msg))  # record time: a little after the stamp
    measured = zip(recording.tracker_times, recording.tracker_positions,
                   recording.tracker_rotations, strict=True)  # fmt: skip
    for t, p, R in measured:
        messages.append((t + 0.004, 1, measurement(t, p, R)))
    messages.sort(key=lambda m: m[0])
    with writer:
        kinds = [_TYPES[message]]
        connections = [
            writer.add_connection(joint_topic, "sensor_msgs/msg/JointState", typestore=store),
            writer.add_connection(measurement_topic, kinds[0], typestore=store),
        ]
        for t, which, msg in messages:
            writer.write(
                connections[which], stamp_ns(t), serialize(msg, connections[which].msgtype)
            )
    return path
