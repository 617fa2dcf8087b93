"""ROS bags on the command line: ``identify --bag ...`` and ``adaptkin convert``.

``adaptkin identify --bag PATH --joint-states TOPIC --measurement TOPIC[:FIELD]`` reads the bag
(:func:`adaptkin.io.rosbag.read_bag`), aligns its streams (:mod:`adaptkin.io.alignment`; the
latency estimated by :func:`adaptkin.calibration.latency.estimate_latency` unless ``--latency``
fixes it), writes the aligned log as ``aligned_log.csv`` and the alignment as
``alignment.json`` into ``--out``, and identifies from that log exactly as from a CSV log
(:func:`bag_input` is the one hook in ``cli_identify``).

``adaptkin convert --bag ... --out log.csv`` writes the aligned log in the CSV format of
:mod:`adaptkin.io.logs` and the alignment beside it (``log.alignment.json``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
import numpy as np

from adaptkin.apps.cli_common import library_errors
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.alignment import DEFAULT_GAP_PERIODS, Alignment
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.robot import Robot

#: The keyword names of :data:`BAG_OPTIONS` (as click passes them).
BAG_KEYS = ("bag", "joint_states", "measurement", "child_frame", "latency", "max_latency",
            "gap_periods", "clock_offset")  # fmt: skip

BAG_OPTIONS = [
    click.option(
        "--bag",
        type=click.Path(path_type=Path),
        help="ROS 1 .bag file or ROS 2 bag folder (sqlite3 or MCAP), instead of --log",
    ),
    click.option(
        "--joint-states",
        default="/joint_states",
        show_default=True,
        help="with --bag: the sensor_msgs/JointState topic",
    ),
    click.option(
        "--measurement",
        help="with --bag: TOPIC[:FIELD], a PoseStamped, PointStamped, TransformStamped or "
        "TFMessage topic; FIELD position (x,y,z; default) or pose (adds rx,ry,rz)",
    ),
    click.option("--child-frame", help="with --bag: the tracked child frame of a TF topic"),
    click.option(
        "--latency",
        type=float,
        help="with --bag: fix the tracker's latency [s] (default: estimated)",
    ),
    click.option(
        "--max-latency",
        type=float,
        default=0.5,
        show_default=True,
        help="with --bag: half-width of the latency search [s]",
    ),
    click.option(
        "--clock-offset",
        callback=lambda _ctx, _param, value: _clock_offset(value),
        help="the tracker's clock ahead of the robot's [s], or 'auto': found by matching the "
        "marker's speed to the joint log's (a tracker export counted from its own start); the "
        "latency is then searched (or --latency fixed) around it",
    ),
    click.option(
        "--gap-periods",
        type=float,
        default=DEFAULT_GAP_PERIODS,
        show_default=True,
        help="with --bag: an interval longer than this many periods is a gap",
    ),
]


def bag_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Add :data:`BAG_OPTIONS` to a command."""
    for option in reversed(BAG_OPTIONS):
        command = option(command)
    return command


def log_from_bag(
    robot: Robot,
    frame: str | None,
    bag: Path,
    joint_states: str,
    measurement: str | None,
    child_frame: str | None = None,
    latency: float | None = None,
    max_latency: float = 0.5,
    gap_periods: float = DEFAULT_GAP_PERIODS,
    joints: list[str] | None = None,
    clock_offset: float | str | None = None,
) -> tuple[MeasurementLog, Alignment]:
    """Read, align (estimating the latency unless given) and return the log.

    Raises:
        InvalidArgument: No ``--measurement``, or neither ``--frame`` nor ``--latency``.
        LogFormatError, NotIdentifiable, MissingExtra: From reading and aligning.
    """
    from adaptkin.calibration.latency import align_recording
    from adaptkin.io.alignment import timed_streams
    from adaptkin.io.rosbag import parse_measurement, read_bag

    if not measurement:
        raise InvalidArgument("--measurement", "with --bag, name the tracker's TOPIC[:FIELD]")
    if frame is None and (latency is None or clock_offset == "auto"):
        raise InvalidArgument(
            "--frame",
            "the latency and clock-offset searches fit the arm: give --frame, or "
            "--latency and a numeric --clock-offset",
        )
    topic, field = parse_measurement(measurement)
    recording = read_bag(bag, joint_states, topic, field, child_frame, robot, joints)
    streams = timed_streams(recording, robot, gap_periods)
    return align_recording(robot, frame or "", streams, latency, max_latency, clock_offset)


def log_from_csvs(
    robot: Robot,
    frame: str | None,
    joint_log: Path,
    tracker_log: Path,
    unit: str,
    time_unit: str,
    latency: float | None = None,
    max_latency: float = 0.5,
    gap_periods: float = DEFAULT_GAP_PERIODS,
    joints: list[str] | None = None,
    clock_offset: float | str | None = None,
) -> tuple[MeasurementLog, Alignment]:
    """A joint log and a tracker export (:mod:`adaptkin.io.stream_csv`) aligned as a bag's
    streams (estimating the latency unless given)."""
    from adaptkin.calibration.latency import align_recording
    from adaptkin.io.alignment import timed_streams
    from adaptkin.io.stream_csv import read_stream_csvs

    if frame is None and (latency is None or clock_offset == "auto"):
        raise InvalidArgument(
            "--frame",
            "the latency and clock-offset searches fit the arm: give --frame, or "
            "--latency and a numeric --clock-offset",
        )
    recording = read_stream_csvs(joint_log, tracker_log, robot, joints, unit, time_unit)
    streams = timed_streams(recording, robot, gap_periods)
    return align_recording(robot, frame or "", streams, latency, max_latency, clock_offset)


def bag_input(
    robot: Robot,
    frame: str,
    log_path: Path | None,
    joints: str | None,
    out: Path,
    bag: dict[str, Any],
) -> tuple[Path, str]:
    """``identify``'s input: ``(log path, joints)``. With ``--bag``, the aligned log written to
    ``out/aligned_log.csv`` (and ``out/alignment.json``); joints default to the bag's, with
    ``--log`` to the log's joint columns that the URDF has.

    Raises:
        InvalidArgument: Both or neither of ``--log`` and ``--bag``; no ``--joints`` with a
            ``--log`` whose header names no joint of the URDF.
    """
    path: Path | None = bag.get("bag")
    if (path is None) == (log_path is None):
        raise InvalidArgument("--log", "give exactly one of --log CSV and --bag PATH")
    if path is None:
        if not joints and Path(str(log_path)).is_file():  # else reading the log says why
            known = set(robot.joint_names)
            logged = [c for c in _joint_columns(log_path) if c in known]
            if not logged and Path(str(log_path)).suffix == ".npz":  # a simulated run.npz
                from adaptkin.io.logs import read_log

                logged = [j for j in read_log(Path(str(log_path)), robot=robot).joints
                          if j in known]  # fmt: skip
            if not logged:
                raise InvalidArgument(
                    "--joints", "the log's header names no joint of the URDF; name the logged "
                    f"joints used, {_logged(log_path)}"
                )  # fmt: skip
            joints = ",".join(logged)
        return Path(str(log_path)), joints or ""
    options = {k: bag[k] for k in BAG_KEYS if k != "bag"}
    wanted = joints.split(",") if joints else None
    log, alignment = log_from_bag(robot, frame, path, **options, joints=wanted)
    for line in alignment.lines():
        click.echo(line)
    written = log.write(out / "aligned_log.csv")
    (out / "alignment.json").write_text(json.dumps(alignment.summary(), indent=2))
    return written, joints or ",".join(log.joints)


@click.command()
@click.option("--urdf", type=click.Path(path_type=Path), required=True, help="nominal URDF")
@click.option("--frame", help="measured frame (e.g. tool0), for the latency search")
@click.option("--joints", help="joints to keep (default: every bag joint the URDF has)")
@bag_options
@click.option(
    "--joint-log",
    type=click.Path(path_type=Path),
    help="instead of --bag: the joint log CSV (a time column t, one column per joint) on the "
    "robot's clock",
)
@click.option(
    "--tracker-log",
    type=click.Path(path_type=Path),
    help="with --joint-log: the tracker export CSV (t, x, y, z[, rx, ry, rz | qx, qy, qz, qw]) "
    "on the tracker's clock",
)
@click.option(
    "--tracker-unit",
    type=click.Choice(["m", "mm"]),
    default="m",
    show_default=True,
    help="with --tracker-log: unit of x, y, z",
)
@click.option(
    "--time-unit",
    type=click.Choice(["s", "ms", "us", "ns"]),
    default="s",
    show_default=True,
    help="with --joint-log: unit of both files' time column",
)
@click.option(
    "--postures",
    type=click.Path(path_type=Path),
    help="instead of --bag or --joint-log: a static-posture session (one row per posture: "
    "x<k>, y<k>, z<k> of the tracked points and the joints, FIGAROH's layout)",
)
@click.option("--point", type=int, default=1, show_default=True,
              help="with --postures: the tracked point k read")  # fmt: skip
@click.option("--base-body", help="with --postures: suffix b of a base body's pose columns "
              "(xb, ..., phizb): the point in that body's frame, posture by posture")  # fmt: skip
@click.option("--orientation", is_flag=True, help="with --postures: also the tracked body's "
              "orientation phix<k>, phiy<k>, phiz<k> (roll-pitch-yaw): a 6-D pose log with "
              "rx, ry, rz (rotation vector)")  # fmt: skip
@click.option("--out", type=click.Path(path_type=Path), required=True, help="CSV log to write")
@library_errors
def convert(
    urdf: Path,
    frame: str | None,
    joints: str | None,
    joint_log: Path | None,
    tracker_log: Path | None,
    tracker_unit: str,
    time_unit: str,
    postures: Path | None,
    point: int,
    base_body: str | None,
    orientation: bool,
    out: Path,
    **bag: Any,
) -> None:
    """Convert a ROS bag, a joint log and a tracker export on two clocks, or a static-posture
    session to an aligned CSV log (and OUT.alignment.json for the first two)."""
    if postures is not None:
        if joint_log is not None or tracker_log is not None or bag["bag"] is not None:
            raise InvalidArgument("--postures", "give one of --postures, --bag, --joint-log")
        from adaptkin.io.mocap import convert_static_postures

        robot = Robot.from_urdf(urdf)
        log = convert_static_postures(postures, out, point=point,
                                      joints=joints.split(",") if joints else None,
                                      robot=robot, base_body=base_body,
                                      orientation=orientation)  # fmt: skip
        click.echo(f"wrote {out} ({len(log)} postures, {int(log.measured.sum())} measured: t, "
                   f"{', '.join(log.joints)}, {', '.join(log.axes)})")  # fmt: skip
        return
    if base_body is not None:
        raise InvalidArgument("--base-body", "goes with --postures")
    if orientation:
        raise InvalidArgument("--orientation", "goes with --postures (other sources carry the "
                              "tracker's orientation columns themselves)")  # fmt: skip
    csvs = joint_log is not None or tracker_log is not None
    if csvs and (joint_log is None or tracker_log is None):
        raise InvalidArgument("--joint-log", "give both --joint-log and --tracker-log")
    if csvs == (bag["bag"] is not None):
        raise InvalidArgument(
            "--bag", "name the bag to convert, or --joint-log and --tracker-log (not both)"
        )
    robot = Robot.from_urdf(urdf)
    options = {k: bag[k] for k in BAG_KEYS if k != "bag"}
    wanted = joints.split(",") if joints else None
    if joint_log is not None and tracker_log is not None:
        timing = {k: options[k] for k in ("latency", "max_latency", "gap_periods",
                                          "clock_offset")}  # fmt: skip
        log, alignment = log_from_csvs(robot, frame, joint_log, tracker_log, tracker_unit,
                                       time_unit, **timing, joints=wanted)  # fmt: skip
    else:
        log, alignment = log_from_bag(robot, frame, bag["bag"], **options, joints=wanted)
    log.write(out)  # written before anything is printed: a closed stdout loses nothing
    report = out.with_suffix(".alignment.json")
    report.write_text(json.dumps(alignment.summary(), indent=2))
    for line in alignment.lines():
        click.echo(line)
    click.echo(f"wrote {out} ({len(log)} samples: t, {', '.join(log.joints)}, "
               f"{', '.join(log.axes)}) and {report}")  # fmt: skip


def _clock_offset(value: str | None) -> float | str | None:
    """``--clock-offset``: None, ``"auto"`` or seconds.

    Raises:
        click.BadParameter: Anything else (a usage error, as for any option's type).
    """
    if value is None or value == "auto":
        return value
    try:
        offset = float(value)
    except ValueError:
        offset = float("nan")
    if not np.isfinite(offset):
        raise click.BadParameter(f"a number of seconds or 'auto', got {value!r}")
    return offset


def _joint_columns(log_path: object) -> list[str]:
    """The log's joint columns: its header without ``t`` and the measurement columns (none
    when the header cannot be read: reading the log then says why)."""
    try:
        with open(str(log_path), encoding="utf-8") as file:
            header = [c.strip() for c in file.readline().split(",")]
    except (OSError, UnicodeDecodeError):
        return []
    return [c for c in header if c and c not in ("t", "x", "y", "z", "rx", "ry", "rz")]


def _logged(log_path: object) -> str:
    """What ``--joints`` could be: the log's joint columns, or an example when there are none."""
    columns = _joint_columns(log_path)
    return (
        f"e.g. --joints {','.join(columns)} (the log's joint columns)"
        if columns
        else ("e.g. j1,j2")
    )
