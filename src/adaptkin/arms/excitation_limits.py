"""The limits of a designed excitation (:mod:`adaptkin.arms.excitation_design`): position,
velocity and acceleration per active joint (:class:`ExcitationLimits`, the URDF's unless given,
:func:`excitation_limits`), and as linear constraints on a joint Fourier series' coefficients
(:func:`limit_constraints`: ``q - q0``, ``qdot`` and ``qddot`` are linear in them,
:func:`adaptkin.sim.fourier_excitation.fourier_basis`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.model.starts import active_limits
from adaptkin.model.task import Task
from adaptkin.sim.fourier_excitation import fourier_basis

__all__ = ["DEFAULT_ACCELERATION", "ExcitationLimits", "excitation_limits", "limit_constraints"]

#: Acceleration limit [rad/s^2] when none is given (URDFs state none).
DEFAULT_ACCELERATION = 5.0


@dataclass(frozen=True)
class ExcitationLimits:
    """Limits of a designed excitation, per active joint (n,).

    Attributes:
        lower, upper: Position limits [rad].
        velocity: ``|qdot| <=`` [rad/s].
        acceleration: ``|qddot| <=`` [rad/s^2].
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def excitation_limits(
    robot: Robot,
    task: Task,
    q0: np.ndarray,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    span: float = np.pi,
) -> ExcitationLimits:
    """The limits of the active joints: the URDF's unless given.

    Args:
        q0: The start (n,) [rad], inside the limits.
        velocity: [rad/s], scalar or (n,); default the URDF's ``velocity`` limits (1 rad/s
            where a URDF gives none).
        acceleration: [rad/s^2], scalar or (n,); default :data:`DEFAULT_ACCELERATION`.
        lower, upper: Position limits (n,) [rad]; default the URDF's
            (:func:`adaptkin.model.starts.active_limits`), within ``q0 +- span``.

    Raises:
        InvalidArgument: A limit not positive, or ``q0`` outside the position limits.
    """
    n = task.n_joints
    urdf_lower, urdf_upper = active_limits(robot, task)
    q0 = np.asarray(q0, dtype=float)
    lo = np.maximum(urdf_lower, q0 - span) if lower is None else np.asarray(lower, float)
    hi = np.minimum(urdf_upper, q0 + span) if upper is None else np.asarray(upper, float)
    if velocity is None:
        urdf = np.asarray(robot.model.velocityLimit)[list(task.v_indices)]
        velocity = np.where(np.isfinite(urdf) & (urdf > 0), urdf, 1.0)
    vel = np.broadcast_to(np.asarray(velocity, float), (n,)).copy()
    acc = np.broadcast_to(np.asarray(DEFAULT_ACCELERATION if acceleration is None
                                     else acceleration, float), (n,)).copy()  # fmt: skip
    for name, value in (("velocity", vel), ("acceleration", acc)):
        if not np.all(np.isfinite(value) & (value > 0)):
            raise InvalidArgument(name, f"limits must be finite and > 0, got {value}")
    if lo.shape != (n,) or hi.shape != (n,) or np.any(q0 < lo) or np.any(q0 > hi):
        raise InvalidArgument(
            "lower, upper", f"the start {np.round(q0, 4)} must lie within [{lo}, {hi}] (n = {n})"
        )
    return ExcitationLimits(lo, hi, vel, acc)


def limit_constraints(
    times: np.ndarray, frequency: float, harmonics: int, q0: np.ndarray, limits: ExcitationLimits
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``G c <= h`` (positions, velocities, accelerations at ``times``) and ``E c = 0``
    (``qdot(0) = 0``), block-diagonal over joints (``c`` joint after joint, ``(a_j, b_j)``)."""
    P, V, A = fourier_basis(times, frequency, harmonics)
    n, width = q0.size, 2 * harmonics
    blocks, bounds, equal = [], [], np.zeros((n, n * width))
    for j in range(n):
        rows = np.vstack([P, -P, V, -V, A, -A])
        block = np.zeros((rows.shape[0], n * width))
        block[:, j * width : (j + 1) * width] = rows
        blocks.append(block)
        k = len(times)
        bounds.append(np.concatenate([
            np.full(k, limits.upper[j] - q0[j]), np.full(k, q0[j] - limits.lower[j]),
            np.full(2 * k, limits.velocity[j]), np.full(2 * k, limits.acceleration[j]),
        ]))  # fmt: skip
        equal[j, j * width : j * width + harmonics] = 1.0
    return np.vstack(blocks), np.concatenate(bounds), equal
