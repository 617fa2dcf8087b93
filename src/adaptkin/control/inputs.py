"""Checks of the controller's inputs, with errors that name what was wrong and what is valid.

The hot path (:meth:`adaptkin.control.controller.AdaptiveController.step`) tests shapes inline
and calls these only to build the error, or for inputs of another shape.
"""

from __future__ import annotations

import numpy as np

from adaptkin._kernels import step as K
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.task import Task


def full_configuration(task: Task, nq: int, q: object) -> np.ndarray:
    """Full configuration (nq,) from active-joint (n,) or full (nq,) positions [rad, m]."""
    array = np.asarray(q, dtype=float)
    if array.shape == (nq,):
        return array
    if array.shape == (task.n_joints,):
        return task.configuration(array)
    raise InvalidArgument(
        "q", f"expected {task.n_joints} active or {nq} joint positions, got shape {array.shape}"
    )


def task_vector(task: Task, value: object, name: str) -> np.ndarray:
    """``value`` as a float array (m,) on the task axes, or :class:`InvalidArgument`."""
    array = np.asarray(value, dtype=float)
    if array.shape != (task.dim,):
        raise InvalidArgument(
            name, f"expected {task.dim} values ({','.join(task.axes)}), got shape {array.shape}"
        )
    return array


def rotations(task: Task, rotation: object, rotation_desired: object) -> tuple[np.ndarray, ...]:
    """The measured and desired rotations (3, 3), shape-checked."""
    if rotation is None or rotation_desired is None:
        raise InvalidArgument(
            "rotation",
            f"task axes {','.join(task.axes)} include orientation: pass the measured and "
            "desired rotations (3, 3)",
        )
    R, R_d = np.asarray(rotation, dtype=float), np.asarray(rotation_desired, dtype=float)
    if R.shape != (3, 3) or R_d.shape != (3, 3):
        raise InvalidArgument(
            "rotation", f"expected (3, 3) matrices, got {R.shape} and {R_d.shape}"
        )
    return R, R_d


def raise_for_status(
    status: int,
    t: float,
    last_t: float | None,
    q: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    xd_dot: np.ndarray,
) -> None:
    """The :class:`InvalidArgument` for an error status of the step kernel (nothing changed)."""
    if status == K.ERR_TIME:
        raise InvalidArgument("t", f"time must increase: {t} after {last_t}")
    if status == K.ERR_Q:
        raise InvalidArgument("q", f"non-finite joint positions: {q}")
    if status == K.ERR_X_INFINITE:
        raise InvalidArgument("x", f"infinite measurement (use NaN for missing): {x}")
    if status == K.ERR_XD:
        raise InvalidArgument("x_desired", f"non-finite entries: {xd}")
    if status == K.ERR_XD_DOT:
        raise InvalidArgument("xd_dot", f"non-finite entries: {xd_dot}")
    if status == K.ERR_ROTATION:
        raise InvalidArgument("rotation", "non-finite rotation matrix")
    raise AssertionError(f"unknown step status {status}")  # pragma: no cover


def null_space_velocity(task: Task, value: object, out: np.ndarray) -> None:
    """Write a redundant task's null-space velocity ``z`` (n,) [rad/s] into ``out`` (zero if
    ``value`` is None), after checking its shape and values.

    Raises:
        InvalidArgument: A square task (no null space), or not ``n`` finite values.
    """
    if task.n_joints == task.dim:
        raise InvalidArgument("null_velocity", "a square task has no null space; give None")
    if value is None:
        out[:] = 0.0
        return
    z = np.asarray(value, dtype=float)
    if z.shape != out.shape or not np.all(np.isfinite(z)):
        raise InvalidArgument(
            "null_velocity",
            f"expected {out.size} finite joint velocities [rad/s] ({', '.join(task.joints)}), "
            f"got {np.array2string(z)}",
        )
    out[:] = z
