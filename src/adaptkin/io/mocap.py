r"""Static-posture motion-capture sessions, read as measurement logs.

A static-posture session is a table with one row per posture the arm held still: the joint
positions, averaged over the plateau, and the points of a tracked rigid body, averaged over the
same interval, expressed in the tracker's frame. This is the CSV layout FIGAROH reads for
geometric calibration (``calibration.data_loader.load_data``; e.g. the TIAGo Qualisys sessions
of ``figaroh-examples``, see ``docs/real-data.md``):

===========================  =================================================================
column                       meaning [unit]
===========================  =================================================================
``x<k>, y<k>, z<k>``         point ``k`` (1, 2, ...) of the tracked body, tracker frame [m]
``phix<k> ... phiz<k>``      optional: the orientation of the tracked body ``k`` (a 6-D
                             sensor: a camera on the flange, a marker triad), roll-pitch-yaw
                             [rad], ``R = Rz(phiz) Ry(phiy) Rx(phix)``, read with
                             ``orientation=True``
``<urdf joint name>``        one column per logged joint: position [rad] (prismatic: [m])
``x<b> ... phiz<b>``         optional: the pose of a tracked body on the robot's base (a mobile
                             base), tracker frame [m] and roll-pitch-yaw [rad]
                             (``R = Rz(phiz) Ry(phiy) Rx(phix)``), read with ``base_body="b"``
anything in ``IGNORED``      bookkeeping (averaging window, noise, provenance): not read
===========================  =================================================================

:func:`read_static_postures` returns one point's positions as a
:class:`~adaptkin.io.logs.MeasurementLog` with ``t`` the posture index (0, 1, 2, ... as float:
the postures are independent, there is no time axis) and axes ``x, y, z`` (with
``orientation=True`` also ``rx, ry, rz``: the orientation as a rotation vector, ``R =
exp3(r)``, so that the fit uses its ``log3`` residual); :func:`convert_static_postures` writes
that log as adaptkin's CSV (``t,<joints>,x,y,z[,rx,ry,rz]``). The tracker frame is *not* the
URDF root frame: the fit must estimate the frame (``base``) and the point's offset on the last
link (``marker``). With ``base_body``, the point is expressed in that body's frame instead,
posture by posture, ``x = R_b^T (p - t_b)`` (and ``R = R_b^T R_p``): a mobile robot that moved
between postures or sessions keeps one frame (the body's pose on the robot is still estimated,
as ``base``), and sessions whose world frames differ share it.

Every problem found is collected, with its line number (the header is line 1), and raised
together as one :class:`~adaptkin.exceptions.LogFormatError`. An empty point cell (or ``nan``)
is a missing measurement (the tracker lost the body) and is read as NaN; joint cells must be
finite numbers.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import MAX_PROBLEMS, MeasurementLog
from adaptkin.model.robot import Robot

#: Columns of FIGAROH's and figaroh-examples' posture files that carry no measurement.
IGNORED = (
    "t",  # the TALOS contact session's recording time [s]
    "t_start_robot",
    "t_end_robot",
    "marker_std_mm",
    "shipped_row",
    "points_in_base_frame",
    "session_id",
    "n_window",
    "n_live",
    "n_base_live",
    "pose_std_mm",
    "pose_std_deg",
    "rigid_body_def",
)

#: The pose columns of a body, before its suffix: position [m], roll-pitch-yaw [rad].
POSE_AXES = ("x", "y", "z", "phix", "phiy", "phiz")

#: A point (or orientation) column: ``x1``, ``phiz2``, ...
_POINT_COLUMN = re.compile(r"^(x|y|z|phix|phiy|phiz)(\d+)$")


def _point_numbers(header: Sequence[str]) -> list[int]:
    """Numbers ``k`` of the points with a complete ``x<k>, y<k>, z<k>`` in the header."""
    found = {int(m.group(2)) for h in header if (m := _POINT_COLUMN.match(h))}
    return sorted(k for k in found if all(f"{a}{k}" in header for a in "xyz"))


def _measurements(x: np.ndarray, body: np.ndarray | None) -> np.ndarray:
    """The read cells ``x`` (K, 3: a position; or K, 6: position and roll-pitch-yaw) as log
    columns: positions, then (K, 6) the orientation as a rotation vector ``log3(R)``; in the
    frames of the body poses ``body`` (K, 6: position, rpy) when given, ``R_b^T (x - t_b)`` and
    ``R_b^T R``. NaN where a cell or the body's pose is missing."""
    import pinocchio as pin

    out = np.full_like(x, np.nan)
    for k in range(len(x)):
        if not np.all(np.isfinite(x[k])) or (body is not None and not np.all(np.isfinite(body[k]))):
            continue
        Rb, tb = (np.eye(3), np.zeros(3)) if body is None else (
            pin.rpy.rpyToMatrix(*body[k, 3:]), body[k, :3])  # fmt: skip
        out[k, :3] = Rb.T @ (x[k, :3] - tb)
        if x.shape[1] == 6:
            out[k, 3:] = pin.log3(Rb.T @ pin.rpy.rpyToMatrix(*x[k, 3:]))
    return out


def _joint_columns(
    header: list[str],
    joints: Sequence[str] | None,
    robot: Robot | None,
) -> tuple[list[str], list[str]]:
    """The joint columns to read, in order, and the header problems."""
    candidates = [h for h in header if not _POINT_COLUMN.match(h) and h not in IGNORED]
    problems: list[str] = []
    if joints is not None:
        missing = [j for j in joints if j not in header]
        if missing:
            problems.append(f"line 1: missing joint columns {missing}")
        return list(joints), problems
    if robot is not None:
        valid = robot.one_dof_joint_names
        unknown = [c for c in candidates if c not in valid]
        if unknown:
            bodies = sorted({c[1:] for c in unknown if c.startswith("x")
                             and all(f"{a}{c[1:]}" in unknown for a in POSE_AXES)})  # fmt: skip
            problems.append(
                f"line 1: columns {unknown} are neither point columns (x1, y1, z1, ...), "
                f"bookkeeping {list(IGNORED)}, nor 1-DoF joints of {robot.name!r}: {valid}"
                + "".join(
                    f"; {', '.join(a + b for a in POSE_AXES)} look like a base body's "
                    f"pose: read them with base_body={b!r} (--base-body {b})"
                    for b in bodies
                )  # fmt: skip
            )
        return [c for c in candidates if c in valid], problems
    return candidates, problems


def read_static_postures(
    path: str | Path,
    point: int = 1,
    joints: Sequence[str] | None = None,
    robot: Robot | None = None,
    min_postures: int = 2,
    base_body: str | None = None,
    orientation: bool = False,
) -> MeasurementLog:
    """Read one point of a static-posture session as a measurement log.

    Args:
        path: The session's CSV file (FIGAROH layout, see the module docstring).
        point: Which tracked point to read (``x<point>, y<point>, z<point>``), from 1.
        joints: Joint columns to read, in this order (other columns are ignored). Default: every
            column that is not a point or bookkeeping column, in file order.
        robot: If given (and ``joints`` is not), those columns must be the robot's 1-DoF joint
            names (URDF names); another column is reported, so a renamed joint is not dropped
            silently.
        min_postures: Fewest rows accepted.
        base_body: Suffix ``b`` of the pose columns ``x<b>, ..., phiz<b>`` of a body on the
            robot's base: the point is expressed in that body's frame (module docstring; a row
            whose body pose is missing is a missing measurement).
        orientation: Also read the body's orientation ``phix<point>, phiy<point>,
            phiz<point>`` (roll-pitch-yaw [rad]): a 6-D pose log, axes ``x, y, z, rx, ry, rz``
            (rotation vector [rad], in the same frame as the point).

    Returns:
        The log: ``t`` the posture index (float), ``q`` the joints [rad, m], ``x`` the point in
        the tracker frame, or the base body's [m] (NaN rows: point not seen), with
        ``orientation`` then its rotation vector [rad], ``path`` the file.

    Raises:
        LogFormatError: Every problem found, with line numbers: missing point or joint columns,
            unknown columns, malformed or non-finite joint cells, ragged rows, too few rows.
        InvalidArgument: ``point`` is not a positive integer.
    """
    path = Path(path)
    if isinstance(point, bool) or not isinstance(point, int) or point < 1:
        raise InvalidArgument("point", f"a point number from 1 is needed, got {point!r}")
    if not path.is_file():
        raise LogFormatError(str(path), ["file not found"])
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (UnicodeDecodeError, csv.Error, OSError) as error:
        raise LogFormatError(str(path), [f"not a UTF-8 CSV text file ({error})"]) from None
    if not rows:
        raise LogFormatError(str(path), ["empty file: expected a header 'x1,y1,z1,...,<joints>'"])
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise LogFormatError(str(path), [f"line 1: repeated columns {repeated}"])
    axes = [f"{a}{point}" for a in (POSE_AXES if orientation else POSE_AXES[:3])]
    problems: list[str] = []
    missing_axes = [a for a in axes[:3] if a not in header]
    if missing_axes:
        problems.append(
            f"line 1: missing point columns {missing_axes}; points in this file: "
            f"{_point_numbers(header)}"
        )
    missing_angles = [a for a in axes[3:] if a not in header]
    if missing_angles:
        angles = sorted({int(m.group(2)) for h in header if (m := _POINT_COLUMN.match(h))
                         and m.group(1) == "phix"})  # fmt: skip
        problems.append(
            f"line 1: orientation asked, missing columns {missing_angles}; bodies with "
            f"'phix<k>' in this file: {angles or 'none'} (without orientation only "
            f"x{point}, y{point}, z{point} are read)"
        )
    pose = [] if base_body is None else [f"{a}{base_body}" for a in POSE_AXES]
    missing_pose = [c for c in pose if c not in header]
    if missing_pose:
        problems.append(f"line 1: missing base-body columns {missing_pose}")
    joint_names, joint_problems = _joint_columns([h for h in header if h not in pose], joints,
                                                 robot)  # fmt: skip
    problems += joint_problems
    if not joint_names and not joint_problems:
        problems.append("line 1: no joint columns")
    if problems:
        raise LogFormatError(str(path), problems)

    col = {name: k for k, name in enumerate(header)}
    data = [row for row in rows[1:] if any(cell.strip() for cell in row)]
    lines = [k + 2 for k, row in enumerate(rows[1:]) if any(cell.strip() for cell in row)]
    K = len(data)
    q = np.full((K, len(joint_names)), np.nan)
    x = np.full((K, len(axes)), np.nan)
    body = np.full((K, len(pose)), np.nan)
    for k, (row, line) in enumerate(zip(data, lines, strict=True)):
        if len(row) != len(header):
            problems.append(f"line {line}: {len(row)} cells, the header has {len(header)}")
            continue
        for j, name in enumerate(joint_names):
            text = row[col[name]].strip()
            try:
                value = float(text)
            except ValueError:
                problems.append(f"line {line}: joint {name!r} is not a number: {text!r}")
                continue
            if not math.isfinite(value):
                problems.append(f"line {line}: joint {name!r} is not finite: {text!r}")
                continue
            q[k, j] = value
        for a, name in enumerate(pose):
            text = row[col[name]].strip()
            if text and text.lower() != "nan":
                try:
                    body[k, a] = float(text)
                except ValueError:
                    problems.append(f"line {line}: column {name!r} is not a number: {text!r}")
        for a, name in enumerate(axes):
            text = row[col[name]].strip()
            if text == "" or text.lower() == "nan":
                continue  # missing measurement
            try:
                value = float(text)
            except ValueError:
                problems.append(f"line {line}: column {name!r} is not a number: {text!r}")
                continue
            if not math.isfinite(value):
                problems.append(f"line {line}: column {name!r} is not finite: {text!r}")
                continue
            x[k, a] = value
    # a point seen on some axes only is not a measurement
    x = _measurements(x, body if pose else None)
    if K < min_postures:
        problems.append(f"{K} postures; at least {min_postures} are needed")
    if problems:
        shown = problems[:MAX_PROBLEMS]
        if len(problems) > MAX_PROBLEMS:
            shown.append(f"... and {len(problems) - MAX_PROBLEMS} more problems")
        raise LogFormatError(str(path), shown)
    t = np.arange(K, dtype=float)
    names = ("x", "y", "z", "rx", "ry", "rz")[: len(axes)]
    return MeasurementLog(t, tuple(joint_names), q, names, x, path)


def convert_static_postures(
    source: str | Path,
    target: str | Path,
    point: int = 1,
    joints: Sequence[str] | None = None,
    robot: Robot | None = None,
    base_body: str | None = None,
    orientation: bool = False,
) -> MeasurementLog:
    """Read a static-posture session and write it as adaptkin's log CSV
    (``t,<joints>,x,y,z[,rx,ry,rz]``).

    Arguments as :func:`read_static_postures`; ``target`` is the CSV to write (overwritten).
    Returns the log that was written (its ``path`` is the source file).
    """
    log = read_static_postures(source, point=point, joints=joints, robot=robot,
                               base_body=base_body, orientation=orientation)  # fmt: skip
    log.write(target)
    return log
