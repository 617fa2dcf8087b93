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
``<urdf joint name>``        one column per logged joint: position [rad] (prismatic: [m])
anything in ``IGNORED``      bookkeeping (averaging window, noise, provenance): not read
===========================  =================================================================

:func:`read_static_postures` returns one point's positions as a
:class:`~adaptkin.io.logs.MeasurementLog` with ``t`` the posture index (0, 1, 2, ... as float:
the postures are independent, there is no time axis) and axes ``x, y, z``;
:func:`convert_static_postures` writes that log as adaptkin's CSV (``t,<joints>,x,y,z``). The
tracker frame is *not* the URDF root frame: the fit must estimate the frame (``base``) and the
point's offset on the last link (``marker``).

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
    "t_start_robot",
    "t_end_robot",
    "marker_std_mm",
    "shipped_row",
    "points_in_base_frame",
    "session_id",
)

#: A point (or orientation) column: ``x1``, ``phiz2``, ...
_POINT_COLUMN = re.compile(r"^(x|y|z|phix|phiy|phiz)(\d+)$")


def _point_numbers(header: Sequence[str]) -> list[int]:
    """Numbers ``k`` of the points with a complete ``x<k>, y<k>, z<k>`` in the header."""
    found = {int(m.group(2)) for h in header if (m := _POINT_COLUMN.match(h))}
    return sorted(k for k in found if all(f"{a}{k}" in header for a in "xyz"))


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
            problems.append(
                f"line 1: columns {unknown} are neither point columns (x1, y1, z1, ...), "
                f"bookkeeping {list(IGNORED)}, nor 1-DoF joints of {robot.name!r}: {valid}"
            )
        return [c for c in candidates if c in valid], problems
    return candidates, problems


def read_static_postures(
    path: str | Path,
    point: int = 1,
    joints: Sequence[str] | None = None,
    robot: Robot | None = None,
    min_postures: int = 2,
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

    Returns:
        The log: ``t`` the posture index (float), ``q`` the joints [rad, m], ``x`` the point in
        the tracker frame [m] (NaN rows: point not seen), ``path`` the file.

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
    axes = [f"x{point}", f"y{point}", f"z{point}"]
    problems: list[str] = []
    missing_axes = [a for a in axes if a not in header]
    if missing_axes:
        problems.append(
            f"line 1: missing point columns {missing_axes}; points in this file: "
            f"{_point_numbers(header)}"
        )
    joint_names, joint_problems = _joint_columns(header, joints, robot)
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
    x = np.full((K, 3), np.nan)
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
    x[~np.all(np.isfinite(x), axis=1)] = np.nan
    if K < min_postures:
        problems.append(f"{K} postures; at least {min_postures} are needed")
    if problems:
        shown = problems[:MAX_PROBLEMS]
        if len(problems) > MAX_PROBLEMS:
            shown.append(f"... and {len(problems) - MAX_PROBLEMS} more problems")
        raise LogFormatError(str(path), shown)
    t = np.arange(K, dtype=float)
    return MeasurementLog(t, tuple(joint_names), q, ("x", "y", "z"), x, path)


def convert_static_postures(
    source: str | Path,
    target: str | Path,
    point: int = 1,
    joints: Sequence[str] | None = None,
    robot: Robot | None = None,
) -> MeasurementLog:
    """Read a static-posture session and write it as adaptkin's log CSV (``t,<joints>,x,y,z``).

    Arguments as :func:`read_static_postures`; ``target`` is the CSV to write (overwritten).
    Returns the log that was written (its ``path`` is the source file).
    """
    log = read_static_postures(source, point=point, joints=joints, robot=robot)
    log.write(target)
    return log
