r"""Measurement logs: what a physical calibration records, read and written with validation.

CSV format (one header row, then one row per sample, SI units):

=====================  =========================================================================
column                 meaning [unit]
=====================  =========================================================================
``t``                  time [s], strictly increasing (irregular spacing is fine)
``<urdf joint name>``  one column per logged joint: its position [rad] (prismatic: [m])
``x``, ``y``, ``z``    measured task-frame position in the URDF root (world) frame [m]
``rx``, ``ry``, ``rz`` optional: measured orientation [rad], where the sensor gives it
=====================  =========================================================================

The measurement columns are any non-empty subset of ``x, y, z, rx, ry, rz`` (the task axes).
An empty cell (or ``nan``) in a measurement column means *missing measurement* (the tracker lost
the target): it is read as NaN, and estimators skip the sample. Joint positions and time must
always be present and finite. Reading also accepts the ``run.npz`` schema of
:mod:`adaptkin.sim.run_result` (a simulated run) and the ``run.npz`` of ``simulate --model``
(:mod:`adaptkin.arms.geometric_pipeline`: full configurations, measured point and orientation;
with the robot given).

Every problem found while reading is collected, with its line number in the file (the header is
line 1), and raised together as one :class:`~adaptkin.exceptions.LogFormatError`. A last row
without a final newline (a recorder killed mid-row) is dropped with a :class:`LogWarning`.

Reading is fast for well-formed files (:mod:`adaptkin.io.csv_table`: blocks of rows parsed by
numpy into one array); a file it cannot parse is read again cell by cell for the problems.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.csv_table import NumericTable, read_numeric_table, split_unterminated
from adaptkin.io.log_writer import LogWriter as LogWriter  # re-exported: its home before
from adaptkin.model.robot import Robot
from adaptkin.model.task import TASK_AXES

#: Problems listed in a LogFormatError before the rest are summarised as a count.
MAX_PROBLEMS = 20


@dataclass
class MeasurementLog:
    """Samples of joint positions and measured task-frame position.

    Attributes:
        t: Times (K,) [s], strictly increasing.
        joints: Logged joint names (n,), URDF names, the column order of ``q``.
        q: Joint positions (K, n) [rad or m], finite.
        axes: Measured task axes (m,), a subset of :data:`adaptkin.model.task.TASK_AXES`.
        x: Measurements (K, m) [m, rad]; a row holding NaN is a missing measurement.
        path: The file the log was read from, if any.
    """

    t: np.ndarray
    joints: tuple[str, ...]
    q: np.ndarray
    axes: tuple[str, ...]
    x: np.ndarray
    path: Path | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def measured(self) -> np.ndarray:
        """Mask (K,) of the samples whose measurement is complete (no NaN)."""
        return np.all(np.isfinite(self.x), axis=1)

    @property
    def columns(self) -> list[str]:
        """Header of the CSV form."""
        return ["t", *self.joints, *self.axes]

    def write(self, path: str | Path) -> Path:
        """Write the CSV form (floats with ``repr`` precision, so a round trip is exact)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with LogWriter(path, self.joints, self.axes, flush=False) as writer:
            for k in range(len(self.t)):
                writer.append(self.t[k], self.q[k], self.x[k])
        return path


def _line_of(problem: str) -> int:
    """Line number a problem message starts with (0 for file-wide problems)."""
    head = problem.split(":", 1)[0]
    return int(head[5:]) if head.startswith("line ") and head[5:].isdigit() else 0


def _check_header(
    header: list[str],
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    robot: Robot | None,
) -> tuple[list[str], list[str], list[str]]:
    """Split the header into joint and axis columns; return (joints, axes, problems)."""
    problems: list[str] = []
    names = [h.strip() for h in header]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        problems.append(f"line 1: repeated columns {repeated}")
    if not names or names[0] != "t":
        problems.append(f"line 1: the first column must be 't' (time [s]), got {names[:1]}")
    rest = [n for n in names if n != "t"]
    found_axes = [n for n in rest if n in TASK_AXES]
    found_joints = [n for n in rest if n not in TASK_AXES]
    if joints is not None:
        missing = [j for j in joints if j not in found_joints]
        unknown = [j for j in found_joints if j not in joints]
        if missing:
            problems.append(f"line 1: missing joint columns {missing}")
        if unknown:
            problems.append(f"line 1: unknown columns {unknown}; expected joints {list(joints)}")
    elif robot is not None:
        valid = robot.one_dof_joint_names
        unknown = [j for j in found_joints if j not in valid]
        if unknown:
            problems.append(
                f"line 1: unknown columns {unknown}; valid columns: t, the joints "
                f"{valid}, and axes {list(TASK_AXES)}"
            )
    if not found_joints and joints is None:
        problems.append("line 1: no joint columns")
    if axes is not None:
        missing = [a for a in axes if a not in found_axes]
        if missing:
            problems.append(f"line 1: missing measurement columns {missing}")
    elif not found_axes:
        problems.append(f"line 1: no measurement columns; expected some of {list(TASK_AXES)}")
    return found_joints, found_axes, problems


def read_log(
    path: str | Path,
    joints: Sequence[str] | None = None,
    axes: Sequence[str] | None = None,
    robot: Robot | None = None,
    min_samples: int = 2,
) -> MeasurementLog:
    """Read and validate a CSV log (or a ``run.npz``).

    Args:
        path: ``.csv`` log, or ``.npz`` in the run schema.
        joints: Joint columns the log must have (and no others), in the order wanted for ``q``;
            default: every non-axis column, in file order.
        axes: Measurement columns wanted, in order; the log must have them (others are ignored).
            Default: every axis column, in file order.
        robot: If given (and ``joints`` is not), joint columns must be its 1-DoF joints.
        min_samples: Fewest rows accepted.

    Returns:
        The log, with NaN where a measurement is missing.

    Raises:
        LogFormatError: Every problem found, with line numbers (header = line 1): missing or
            unknown columns, malformed or non-finite cells, non-increasing time, too few rows.
    """
    path = Path(path)
    if not path.is_file():
        raise LogFormatError(str(path), ["file not found"])
    if path.suffix == ".npz":
        from adaptkin.io.run_logs import read_run_log

        return read_run_log(path, joints, axes, robot, min_samples)
    try:
        table = read_numeric_table(path)
    except OSError as error:
        raise LogFormatError(str(path), [f"cannot read the file ({error})"]) from None
    if table is not None:
        log = _from_table(table, path, joints, axes, robot, min_samples)
        if log is not None:
            if table.unterminated is not None:
                _warn_unterminated(path, len(table.values) + 2, table.unterminated)
            return log
    return _read_cells(path, joints, axes, robot, min_samples)


class LogWarning(UserWarning):
    """Something in a log was read with a repair (e.g. a cut last row dropped)."""


def _warn_unterminated(path: Path, line: int, text: str) -> None:
    shown = text if len(text) <= 60 else text[:57] + "..."
    warnings.warn(
        f"{path}: line {line} has no final newline (the file was cut while it was written?); "
        f"dropped that row: {shown!r}",
        LogWarning,
        stacklevel=3,
    )


def _from_table(
    table: NumericTable,
    path: Path,
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    robot: Robot | None,
    min_samples: int,
) -> MeasurementLog | None:
    """The log from the fast parser's table, or None when anything is wrong (the cell-by-cell
    reader then reports it with line numbers)."""
    header = table.header
    found_joints, found_axes, problems = _check_header(header, joints, axes, robot)
    if problems:
        raise LogFormatError(str(path), problems)
    values = table.values
    if len(values) < min_samples:
        return None
    col = {name: k for k, name in enumerate(header)}
    order_joints = list(joints) if joints is not None else found_joints
    order_axes = list(axes) if axes is not None else found_axes
    t = values[:, 0]
    q = values[:, [col[j] for j in order_joints]]
    x = values[:, [col[a] for a in order_axes]]
    if not (np.isfinite(t).all() and np.isfinite(q).all() and not np.isinf(x).any()):
        return None
    if len(t) > 1 and not bool(np.all(t[1:] > t[:-1])):
        return None
    return MeasurementLog(t.copy(), tuple(order_joints), q, tuple(order_axes), x, path)


def _read_cells(
    path: Path,
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    robot: Robot | None,
    min_samples: int,
) -> MeasurementLog:
    """:func:`read_log` cell by cell, every problem collected with its line number."""
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            text, unterminated = split_unterminated(handle.read())
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except (UnicodeDecodeError, csv.Error, OSError) as error:
        raise LogFormatError(
            str(path),
            [f"not a UTF-8 CSV text file ({error}); expected a header 't,<joints>,x,y,z'"],
        ) from None
    if not rows:
        raise LogFormatError(str(path), ["empty file: expected a header row 't,<joints>,x,y,z'"])
    header = [h.strip() for h in rows[0]]
    found_joints, found_axes, problems = _check_header(header, joints, axes, robot)
    if problems:
        raise LogFormatError(str(path), problems)
    order_joints = list(joints) if joints is not None else found_joints
    order_axes = list(axes) if axes is not None else found_axes
    col = {name: k for k, name in enumerate(header)}
    joint_cols = [col[j] for j in order_joints]
    axis_cols = [col[a] for a in order_axes]
    data = rows[1:]
    K = len(data)
    t = np.full(K, np.nan)
    q = np.full((K, len(joint_cols)), np.nan)
    x = np.full((K, len(axis_cols)), np.nan)
    for k, row in enumerate(data):
        line = k + 2
        if len(row) != len(header):
            problems.append(f"line {line}: {len(row)} cells, the header has {len(header)}")
            continue

        def number(cell: str, name: str, allow_empty: bool, line: int = line) -> float:
            text = cell.strip()
            if text == "" or text.lower() == "nan":
                if allow_empty:
                    return math.nan
                problems.append(f"line {line}: column {name!r} is empty (or nan)")
                return math.nan
            try:
                value = float(text)
            except ValueError:
                problems.append(f"line {line}: column {name!r} is not a number: {text!r}")
                return math.nan
            if not math.isfinite(value):
                problems.append(f"line {line}: column {name!r} is not finite: {text!r}")
                return math.nan
            return value

        t[k] = number(row[0], "t", False)
        for j, c in enumerate(joint_cols):
            q[k, j] = number(row[c], header[c], False)
        for a, c in enumerate(axis_cols):
            x[k, a] = number(row[c], header[c], True)
    finite_t = np.isfinite(t)
    for k in range(1, K):
        if finite_t[k] and finite_t[k - 1] and t[k] <= t[k - 1]:
            problems.append(
                f"line {k + 2}: time does not increase: "
                f"t = {float(t[k])!r} s after {float(t[k - 1])!r} s"
            )
    problems.sort(key=_line_of)
    if K < min_samples:
        problems.append(f"{K} samples; at least {min_samples} are needed")
    if problems:
        shown = problems[:MAX_PROBLEMS]
        if len(problems) > MAX_PROBLEMS:
            shown.append(f"... and {len(problems) - MAX_PROBLEMS} more problems")
        raise LogFormatError(str(path), shown)
    if unterminated is not None:
        _warn_unterminated(path, K + 2, unterminated)
    return MeasurementLog(t, tuple(order_joints), q, tuple(order_axes), x, path)


def log_arrays(
    robot: Robot, log: MeasurementLog, joints: Sequence[str] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(q (K, nq), x (K, 3), R (K, 3, 3) or None)`` of the log's measured samples.

    Joints not logged are locked at the neutral configuration; continuous joints' angles go
    into Pinocchio's ``(cos, sin)``.

    Raises:
        InvalidArgument: The log lacks a position axis, or names a joint the robot lacks.
    """
    for axis in ("x", "y", "z"):
        if axis not in log.axes:
            raise InvalidArgument("log", f"needs columns x, y, z; has {', '.join(log.axes)}")
    names = list(log.joints if joints is None else joints)
    measured = log.measured
    x = log.x[measured][:, [log.axes.index(a) for a in ("x", "y", "z")]]
    q = robot.configurations(names, log.q[measured][:, [log.joints.index(j) for j in names]])
    R = None
    if all(a in log.axes for a in ("rx", "ry", "rz")):
        vectors = log.x[measured][:, [log.axes.index(a) for a in ("rx", "ry", "rz")]]
        R = np.array([pin.exp3(v) for v in vectors])
    return q, x, R
