r"""A joint log and a tracker export, two CSV files on two clocks, as one recording to align.

Outside ROS, a calibration session usually leaves two files: the robot controller's joint log
and the motion-capture system's export, each stamped by its own clock, at its own rate. This
module reads them into the two streams of a :class:`adaptkin.io.rosbag.BagRecording`, so that
they go through the same alignment as a bag (:mod:`adaptkin.io.alignment`: cubic interpolation
of the joints per stretch between gaps, repeated and out-of-order stamps counted, the latency
estimated by :func:`adaptkin.calibration.latency.estimate_latency` or given).

**Joint log**: a header line, then numbers; a time column (``t``, ``time`` or ``stamp``, in
``time_unit``) and one column per joint, named as in the URDF [rad, or m for prismatic joints].
Columns the URDF lacks are ignored and noted (a gripper, say); with ``joints``, only those are
kept and each must be present.

**Tracker export**: a time column as above, the position ``x, y, z`` in ``unit`` (``m`` or
``mm``, as motion-capture systems often export), and optionally the orientation as a rotation
vector ``rx, ry, rz`` [rad] or a unit quaternion ``qx, qy, qz, qw``; other columns (frame
numbers, residuals) are ignored and noted. A row with an empty or NaN position is a dropout:
left out and counted. Positions are in the tracker's frame: fit the base pose
(``identify --model full --base``) unless it is registered to the URDF root.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.csv_table import read_numeric_table
from adaptkin.io.rosbag import BagRecording, Stream
from adaptkin.model.robot import Robot

__all__ = ["TIME_COLUMNS", "UNITS", "read_stream_csvs"]

#: Names accepted for the time column.
TIME_COLUMNS = ("t", "time", "stamp")
#: Position units of a tracker export and their factor to metres.
UNITS = {"m": 1.0, "mm": 1e-3}
_TIME_UNITS = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}


def _table(path: Path) -> tuple[list[str], np.ndarray]:
    if not path.is_file():
        raise InvalidArgument("path", f"{path} is not a file")
    table = read_numeric_table(path)
    if table is None:
        raise LogFormatError(
            str(path), ["not a CSV of numbers under one header line (a cell is not a number?)"]
        )
    if len(table.values) < 2:
        raise LogFormatError(str(path), [f"{len(table.values)} data rows; need at least 2"])
    return table.header, table.values


def _stamps(path: Path, header: list[str], values: np.ndarray, time_unit: str) -> np.ndarray:
    found = [c for c in TIME_COLUMNS if c in header]
    if not found:
        raise LogFormatError(
            str(path), [f"no time column: name one of {', '.join(TIME_COLUMNS)}; has "
                        f"{', '.join(header)}"]
        )  # fmt: skip
    t = values[:, header.index(found[0])]
    if not np.all(np.isfinite(t)):
        rows = np.flatnonzero(~np.isfinite(t))[:5] + 2
        raise LogFormatError(str(path), [f"empty or non-finite time on lines {rows.tolist()}"])
    return np.round(t * _TIME_UNITS[time_unit]).astype(np.int64)


def _joint_stream(path: Path, robot: Robot, joints: Sequence[str] | None, time_unit: str) -> Stream:
    header, values = _table(path)
    stamps = _stamps(path, header, values, time_unit)
    known = set(robot.one_dof_joint_names)
    columns = [c for c in header if c not in TIME_COLUMNS]
    if joints is not None:
        missing = [j for j in joints if j not in columns]
        if missing:
            raise LogFormatError(
                str(path), [f"joints {', '.join(missing)} not in the header ({', '.join(header)})"]
            )
        unknown = [j for j in joints if j not in known]
        if unknown:
            raise InvalidArgument(
                "joints", f"{', '.join(unknown)} not in the URDF; it has {', '.join(sorted(known))}"
            )
        names = list(joints)
    else:
        names = [c for c in columns if c in known]
    if not names:
        raise LogFormatError(
            str(path), [f"no column is a URDF joint ({', '.join(sorted(known))}); header: "
                        f"{', '.join(header)}"]
        )  # fmt: skip
    ignored = [c for c in columns if c not in names]
    q = values[:, [header.index(n) for n in names]]
    bad = ~np.all(np.isfinite(q), axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)[:5] + 2
        raise LogFormatError(
            str(path), [f"empty or non-finite joint values on lines {rows.tolist()}"]
        )
    notes = [f"ignored columns: {', '.join(ignored)}"] if ignored else []
    return Stream(str(path), "csv/joints", stamps, tuple(names), q, notes=notes)


def _orientation(header: list[str], values: np.ndarray) -> np.ndarray | None:
    if all(c in header for c in ("rx", "ry", "rz")):
        return values[:, [header.index(c) for c in ("rx", "ry", "rz")]]
    if all(c in header for c in ("qx", "qy", "qz", "qw")):
        quaternions = values[:, [header.index(c) for c in ("qx", "qy", "qz", "qw")]]
        vectors = np.full((len(values), 3), np.nan)
        for k, (x, y, z, w) in enumerate(quaternions):
            norm = np.sqrt(x * x + y * y + z * z + w * w)
            if np.isfinite(norm) and norm > 0:
                vectors[k] = pin.log3(pin.Quaternion(w, x, y, z).normalized().matrix())
        return vectors
    return None


def _tracker_stream(path: Path, unit: str, time_unit: str) -> Stream:
    header, values = _table(path)
    stamps = _stamps(path, header, values, time_unit)
    if not all(c in header for c in ("x", "y", "z")):
        raise LogFormatError(
            str(path), [f"needs position columns x, y, z; has {', '.join(header)}"]
        )
    x = values[:, [header.index(c) for c in ("x", "y", "z")]] * UNITS[unit]
    rotation = _orientation(header, values)
    names = ("x", "y", "z") if rotation is None else ("x", "y", "z", "rx", "ry", "rz")
    data = x if rotation is None else np.concatenate([x, rotation], axis=1)
    used = {*TIME_COLUMNS, "x", "y", "z", "rx", "ry", "rz", "qx", "qy", "qz", "qw"}
    ignored = [c for c in header if c not in used]
    kept = np.all(np.isfinite(data), axis=1)
    notes = [f"ignored columns: {', '.join(ignored)}"] if ignored else []
    if not kept.all():
        notes.append(f"{int((~kept).sum())} rows without a measurement (dropouts) left out")
    return Stream(str(path), "csv/tracker", stamps[kept], names, data[kept],
                  skipped=int((~kept).sum()), notes=notes)  # fmt: skip


def read_stream_csvs(
    joint_path: str | Path,
    tracker_path: str | Path,
    robot: Robot,
    joints: Sequence[str] | None = None,
    unit: str = "m",
    time_unit: str = "s",
) -> BagRecording:
    """The two streams of a joint log and a tracker export (module docstring), unaligned.

    Args:
        joint_path: The joint log.
        tracker_path: The tracker export.
        robot: The nominal robot (its joint names select the joint columns).
        joints: Joints to keep (default: every column the URDF has).
        unit: The tracker's position unit, ``m`` or ``mm``.
        time_unit: Both files' time unit, ``s``, ``ms``, ``us`` or ``ns``.

    Raises:
        InvalidArgument: An unknown unit, a missing file, or a joint the URDF lacks.
        LogFormatError: A file without a time column, positions or joints, or with a cell that
            is not a number.
    """
    if unit not in UNITS:
        raise InvalidArgument("unit", f"must be one of {', '.join(UNITS)}, got {unit!r}")
    if time_unit not in _TIME_UNITS:
        raise InvalidArgument(
            "time_unit", f"must be one of {', '.join(_TIME_UNITS)}, got {time_unit!r}"
        )
    joint_path, tracker_path = Path(joint_path), Path(tracker_path)
    joint_stream = _joint_stream(joint_path, robot, joints, time_unit)
    tracker = _tracker_stream(tracker_path, unit, time_unit)
    topics = {str(joint_path): joint_stream.msgtype, str(tracker_path): tracker.msgtype}
    return BagRecording(joint_path, joint_stream, tracker, topics)
