"""Simulated runs read as measurement logs (:func:`adaptkin.io.logs.read_log` on a ``.npz``).

Two ``run.npz`` schemas are read: the translation model's
(:class:`adaptkin.sim.run_result.RunResult`: the measured ``x`` on the task axes and the active
joints of ``q``) and that of ``simulate --model offsets|full``
(:class:`adaptkin.arms.geometric_pipeline.GeometricSimulation`: full configurations ``q``, the
measured point ``x`` (K, 3) [m] and orientation ``R`` (K, 3, 3) in the tracker frame, with the
robot's one-dof ``joints`` and the measured ``axes``), told apart by their keys. Full
configurations need the robot to become joint positions
(:meth:`adaptkin.model.robot.Robot.joint_positions`); orientations become rotation vectors
``log3(R)`` [rad].
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.robot import Robot

__all__ = ["read_run_log"]


def read_run_log(
    path: Path,
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    robot: Robot | None,
    min_samples: int,
) -> MeasurementLog:
    """A run.npz of either schema (module docstring) as a log: the measured ``x`` and the joints
    of ``q`` (full configurations are turned into joint positions, a continuous joint's
    ``(cos, sin)`` into its angle, by :meth:`adaptkin.model.robot.Robot.joint_positions`).

    Raises:
        LogFormatError: Not a run.npz (truncated, missing keys), joints or axes it lacks, full
            configurations without the robot, too few samples, time not increasing.
    """
    from adaptkin.sim.run_result import RunResult

    try:
        with np.load(path) as stored:
            data = {k: stored[k] for k in stored.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:  # truncated, not an npz
        raise LogFormatError(str(path), [f"not a run.npz: {error}"]) from None
    if "theta_true" in data and "x_desired" not in data:
        return _read_geometric_run(path, data, joints, axes, robot, min_samples)
    try:
        run = RunResult.load(path)
    except (InvalidArgument, OSError, ValueError) as error:
        raise LogFormatError(str(path), [f"not a run.npz: {error}"]) from error
    run_joints, run_axes = list(run.joints), list(run.axes)
    want_joints, want_axes, problems = _selection(run_joints, run_axes, joints, axes,
                                                  len(run.t), min_samples)  # fmt: skip
    if run.q.shape[1] != len(run_joints) and robot is None:
        problems.append("q holds full configurations: pass the robot to pick the joints")
    if problems:
        raise LogFormatError(str(path), problems)
    if run.q.shape[1] == len(run_joints):
        q = run.q[:, [run_joints.index(j) for j in want_joints]]
    elif robot is not None:
        q = robot.joint_positions(want_joints, run.q)
    x = run.x[:, [run_axes.index(a) for a in want_axes]]
    _check_increasing(path, run.t)
    return MeasurementLog(
        run.t.copy(), tuple(want_joints), q.copy(), tuple(want_axes), x.copy(), path
    )


def _selection(
    run_joints: list[str],
    run_axes: list[str],
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    samples: int,
    min_samples: int,
) -> tuple[list[str], list[str], list[str]]:
    """``(joints, axes, problems)``: the joints and axes asked for (default: the run's), and
    what the run lacks of them or of samples."""
    want_joints = list(joints) if joints is not None else run_joints
    want_axes = list(axes) if axes is not None else run_axes
    problems = []
    for what, wanted, have in (("joints", want_joints, run_joints), ("axes", want_axes, run_axes)):
        missing = [w for w in wanted if w not in have]
        if missing:
            problems.append(f"run has {what} {have}, missing {missing}")
    if samples < min_samples:
        problems.append(f"{samples} samples; at least {min_samples} are needed")
    return want_joints, want_axes, problems


def _read_geometric_run(
    path: Path,
    data: dict[str, np.ndarray],
    joints: Sequence[str] | None,
    axes: Sequence[str] | None,
    robot: Robot | None,
    min_samples: int,
) -> MeasurementLog:
    """The ``run.npz`` of ``simulate --model offsets|full``
    (:class:`adaptkin.arms.geometric_pipeline.GeometricSimulation`) as a log: every joint of
    ``joints`` (its ``joints`` entry, the robot's one-dof joints), the measured point
    ``x, y, z`` and, when the run's task had them, the measured orientation as rotation vectors
    ``rx, ry, rz`` (``log3(R)``)."""
    problems = []
    for key in ("t", "q", "x", "R"):
        if key not in data:
            problems.append(f"not a run.npz of simulate --model: lacks {key!r}")
    if robot is None:
        problems.append("q holds full configurations: pass the robot to pick the joints")
    if problems:
        raise LogFormatError(str(path), problems)
    assert robot is not None
    run_joints = [str(j) for j in data.get("joints", robot.one_dof_joint_names)]
    run_axes = [str(a) for a in data.get("axes", ["x", "y", "z"])]
    t = np.asarray(data["t"], dtype=float)
    want_joints, want_axes, problems = _selection(run_joints, run_axes, joints, axes, len(t),
                                                  min_samples)  # fmt: skip
    if problems:
        raise LogFormatError(str(path), problems)
    import pinocchio as pin

    q = robot.joint_positions(want_joints, np.asarray(data["q"], dtype=float))
    vectors = np.array([pin.log3(R) for R in np.asarray(data["R"], dtype=float)])
    columns = {"x": data["x"][:, 0], "y": data["x"][:, 1], "z": data["x"][:, 2],
               "rx": vectors[:, 0], "ry": vectors[:, 1], "rz": vectors[:, 2]}  # fmt: skip
    x = np.stack([columns[a] for a in want_axes], axis=1)
    _check_increasing(path, t)
    return MeasurementLog(t.copy(), tuple(want_joints), q, tuple(want_axes), x, path)


def _check_increasing(path: Path, t: np.ndarray) -> None:
    """A run's times must increase (the first ten samples where they do not are named)."""
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise LogFormatError(str(path), [f"time does not increase at samples {bad[:10] + 1}"])
