"""Checks of the controller's inputs, with errors that name what was wrong and what is valid.

The hot path (:meth:`adaptkin.control.controller.AdaptiveController.step`) tests shapes inline
and calls these only to build the error, or for inputs of another shape.
"""

from __future__ import annotations

import math

import numpy as np

from adaptkin._kernels import geometric_step as G
from adaptkin._kernels import step as K
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.task import Task


def as_floats(value: object, name: str) -> np.ndarray:
    """``value`` as a float array, or :class:`InvalidArgument` naming ``name`` (strings, ragged
    lists and other non-numbers)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(name, f"expected numbers, got {value!r} ({error})") from None


def full_configuration(task: Task, nq: int, q: object) -> np.ndarray:
    """Full configuration (nq,) from active-joint (n,) or full (nq,) positions [rad, m]."""
    array = as_floats(q, "q")
    if array.shape == (nq,):
        return array
    if array.shape == (task.n_joints,):
        return task.configuration(array)
    raise InvalidArgument(
        "q", f"expected {task.n_joints} active or {nq} joint positions, got shape {array.shape}"
    )


def task_vector(task: Task, value: object, name: str) -> np.ndarray:
    """``value`` as a float array (m,) on the task axes, or :class:`InvalidArgument`."""
    array = as_floats(value, name)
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
    R, R_d = as_floats(rotation, "rotation"), as_floats(rotation_desired, "rotation_desired")
    if R.shape != (3, 3) or R_d.shape != (3, 3):
        raise InvalidArgument(
            "rotation", f"expected (3, 3) matrices, got {R.shape} and {R_d.shape}"
        )
    return R, R_d


def rotation_problem(R: np.ndarray) -> str | None:
    """Why ``R`` (3, 3) is not a rotation, or None: non-finite, not orthonormal
    (``max |R^T R - I|`` above :data:`adaptkin._kernels.step.ROTATION_TOLERANCE`) or improper."""
    if not np.all(np.isfinite(R)):
        return "has non-finite entries"
    deviation = float(np.abs(R.T @ R - np.eye(3)).max())
    if deviation > K.ROTATION_TOLERANCE:
        return (
            f"is not orthonormal: max |R^T R - I| = {deviation:.3g} > {K.ROTATION_TOLERANCE:g} "
            "(re-orthonormalise it, e.g. from a unit quaternion)"
        )
    if np.linalg.det(R) <= 0:
        return "is a reflection (det R < 0), not a rotation"
    return None


def check_rotations(R: np.ndarray, R_d: np.ndarray) -> None:
    """:class:`InvalidArgument` naming the first of ``R``, ``R_d`` that is not a rotation."""
    for name, matrix in (("rotation", R), ("rotation_desired", R_d)):
        problem = rotation_problem(matrix)
        if problem is not None:
            raise InvalidArgument(name, f"{problem}: {matrix.tolist()}")


def raise_for_status(
    status: int,
    t: float,
    last_t: float | None,
    q: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    xd_dot: np.ndarray,
    R: np.ndarray | None = None,
    R_d: np.ndarray | None = None,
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
        if R is not None and R_d is not None:
            check_rotations(R, R_d)
        raise InvalidArgument("rotation", "non-finite or non-orthonormal rotation matrix")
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


def geometric_inputs(
    task: Task, nq: int, orientation: bool, last_t: float | None, t: float, q: object,
    x: object, x_desired: object, xd_dot: object, rotation: object, rotation_desired: object,
) -> tuple[float, np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # noqa: E501  # fmt: skip
    """The checked arguments of :meth:`adaptkin.control.geometric_controller.
    GeometricController.step`: ``(t, q_full, x, measured, x_desired, xd_dot, R, R_d)`` (``x``
    a placeholder and ``measured`` False for a missing or non-finite point; identities for
    rotations not given on a position task).

    Raises:
        InvalidArgument: Time not after ``last_t``, wrong shapes, non-finite values, a pose
            task without rotations, rotations that are not.
    """
    eye3 = np.eye(3)
    t = float(t)
    if not math.isfinite(t) or (last_t is not None and not t > last_t):
        raise InvalidArgument("t", f"time must be finite and increase: {t} after {last_t}")
    q_arr = as_floats(q, "q")
    q_full = q_arr if q_arr.shape == (nq,) else task.configuration(q_arr)
    xd = as_floats(x_desired, "x_desired")
    xd_dot = as_floats(xd_dot, "xd_dot")
    m = task.dim
    if xd.shape != (m,) or xd_dot.shape != (m,):
        raise InvalidArgument("x_desired", f"need ({m},) desired position and velocity")
    x_m = eye3[0] if x is None else as_floats(x, "x")
    if x_m.shape != (3,):
        raise InvalidArgument("x", f"the measured point has 3 components, got {x_m.shape}")
    R = eye3 if rotation is None else as_floats(rotation, "rotation")
    R_d = eye3 if rotation_desired is None else as_floats(rotation_desired, "rotation_desired")
    if orientation and (rotation is None or rotation_desired is None):
        raise InvalidArgument("rotation", "a pose task needs the measured and desired rotations")
    if R.shape != (3, 3) or R_d.shape != (3, 3):
        raise InvalidArgument("rotation", "need finite (3, 3) rotations")
    # every value check in one compiled call (about 0.1 us); numpy only words the error
    status = G.geometric_inputs(q_full, x_m, xd, xd_dot, R, R_d, orientation)
    if status == G.INPUTS_BAD:
        _input_error(q_full, xd, xd_dot, R, R_d)
    measured = x is not None and status == G.INPUTS_OK
    return t, q_full, x_m, measured, xd, xd_dot, R, R_d


def _input_error(
    q: np.ndarray, xd: np.ndarray, xd_dot: np.ndarray, R: np.ndarray, R_d: np.ndarray
) -> None:
    """Raise the :class:`InvalidArgument` for inputs the compiled check refused."""
    if not np.all(np.isfinite(q)):
        raise InvalidArgument("q", f"non-finite joint positions: {q}")
    if not (np.all(np.isfinite(xd)) and np.all(np.isfinite(xd_dot))):
        raise InvalidArgument("x_desired", "non-finite desired position or velocity")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(R_d))):
        raise InvalidArgument("rotation", "need finite (3, 3) rotations")
    check_rotations(R, R_d)
    raise AssertionError("the compiled input check refused valid inputs")  # pragma: no cover
