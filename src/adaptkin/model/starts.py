"""Choosing a well-conditioned starting configuration for a task."""

from __future__ import annotations

import numpy as np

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
