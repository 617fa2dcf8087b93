"""Choosing a well-conditioned starting configuration for a task."""

from __future__ import annotations

import numpy as np

from adaptkin.exceptions import InvalidTask
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


def active_limits(robot: Robot, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Position limits (n,) of the active joints, with unbounded ones clipped to +-pi [rad].

    A joint whose URDF gives no usable range (``upper <= lower``, e.g. example-robot-data's
    double pendulum declares ``[0, 0]``) is treated as unbounded.
    """
    model = robot.model
    lower, upper = np.full(task.n_joints, -np.pi), np.full(task.n_joints, np.pi)
    for k, (index, size) in enumerate(zip(task.q_indices, task.q_sizes, strict=True)):
        if size == 1:  # continuous joints (size 2) keep +-pi
            lower[k] = max(model.lowerPositionLimit[index], -np.pi)
            upper[k] = min(model.upperPositionLimit[index], np.pi)
    empty = upper <= lower
    lower[empty], upper[empty] = -np.pi, np.pi
    return lower, upper


def choose_start(
    robot: Robot, parameters: ParameterSet, task: Task, seed: int = 0, samples: int = 256
) -> np.ndarray:
    """Active-joint configuration (n,) [rad] in the middle 60 % of the joint ranges that
    maximises the smallest singular value of the nominal task Jacobian (seeded random search)."""
    regressor = KinematicRegressor(robot, parameters, task)
    lower, upper = active_limits(robot, task)
    centre, half = (lower + upper) / 2, 0.3 * (upper - lower)
    rng = np.random.default_rng(seed)
    best, best_sigma = centre, -1.0
    for _ in range(samples):
        q_active = centre + rng.uniform(-1, 1, size=centre.size) * half
        J = regressor.evaluate(task.configuration(q_active)).J_nominal
        sigma = float(np.linalg.svd(J, compute_uv=False)[-1])
        if sigma > best_sigma:
            best, best_sigma = q_active, sigma
    return best


#: A task Jacobian whose ``sigma_min / sigma_max`` stays below this at every sampled
#: configuration is singular everywhere (its rank is structural, not a pose's accident).
SINGULAR_TOLERANCE = 1e-9


def check_task_rank(
    robot: Robot, parameters: ParameterSet, task: Task, seed: int = 0, samples: int = 64
) -> None:
    """Refuse a task whose nominal Jacobian is singular at every configuration.

    Seeded uniform configurations of the active joints in their limits; the task is refused
    when ``sigma_min(J) <= SINGULAR_TOLERANCE * sigma_max(J)`` at all of them: control law (6)
    cannot move the frame along some task direction anywhere, so tracking stalls and nothing is
    learned along it.

    Raises:
        InvalidTask: Singular everywhere; names the rank, the direction that no joint moves (in
            task axes, at the best configuration) and what to change.
    """
    regressor = KinematicRegressor(robot, parameters, task)
    lower, upper = active_limits(robot, task)
    rng = np.random.default_rng(seed)
    best_ratio, best_U, best_s = -1.0, np.eye(task.dim), np.zeros(task.dim)
    for _ in range(samples):
        J = regressor.evaluate(task.configuration(rng.uniform(lower, upper))).J_nominal
        U, s, _ = np.linalg.svd(J)
        ratio = float(s[-1] / s[0]) if s[0] > 0 else 0.0
        if ratio > SINGULAR_TOLERANCE:
            return
        if ratio > best_ratio:
            best_ratio, best_U, best_s = ratio, U, s
    rank = int(np.sum(best_s > SINGULAR_TOLERANCE * max(float(best_s[0]), 1e-300)))
    direction = best_U[:, -1]
    text = ", ".join(f"{v:+.2f} {a}" for v, a in zip(direction, task.axes, strict=True))
    raise InvalidTask(
        f"the Jacobian of {task.frame!r} on axes {','.join(task.axes)} with joints "
        f"{','.join(task.joints)} is singular at every configuration (rank {rank} of "
        f"{task.dim} at best over {samples} configurations): no joint moves the frame along "
        f"({text}); choose active joints whose axes are not parallel, or fewer task axes"
    )
