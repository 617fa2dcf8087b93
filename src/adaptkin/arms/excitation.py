r"""The default desired trajectory of an arm: a reachable, well-conditioned joint excitation.

:func:`reachable_excitation` draws joint multi-sines
(:class:`~adaptkin.sim.trajectories.JointExcitation`) of the active joints around a start ``q0``
[rad], inside their limits, mapped through the nominal model, and keeps the first whose smallest
singular value of the nominal task Jacobian, :func:`sigma_min_along` [m/rad], stays above a
fraction of its value at ``q0``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.starts import active_limits
from adaptkin.model.task import Task
from adaptkin.sim.trajectories import JointExcitation

__all__ = ["ARM_FREQUENCIES", "reachable_excitation", "sigma_min_along"]

#: Base frequencies [Hz] of the default excitation; a 5-10 s run sees about one period.
ARM_FREQUENCIES = (0.13, 0.31)


def sigma_min_along(trajectory: JointExcitation, duration: float, samples: int = 200) -> np.ndarray:
    """Smallest singular value of the nominal task Jacobian at ``samples`` times in
    ``[0, duration]`` along a joint excitation [m/rad]."""
    regressor, task = trajectory.regressor, trajectory.regressor.task
    values = []
    for t in np.linspace(0.0, duration, samples):
        q_active, _ = trajectory.joint_sample(float(t))
        J = regressor.evaluate(task.configuration(q_active)).J_nominal
        values.append(np.linalg.svd(J, compute_uv=False)[-1])
    return np.array(values)


def reachable_excitation(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    q0: np.ndarray,
    duration: float,
    seed: int = 0,
    amplitude: float = 0.6,
    frequencies: Sequence[float] = ARM_FREQUENCIES,
    min_sigma_ratio: float = 0.3,
    attempts: int = 8,
) -> JointExcitation:
    """A joint multi-sine of the active joints, inside their limits, away from singularities.

    Candidates (phase seeds ``seed, seed + 1, ...``, amplitude shrinking by 0.8 each time) are
    mapped through the nominal model; the first whose smallest singular value of the nominal
    task Jacobian stays above ``min_sigma_ratio * sigma_min(J(q0))`` over ``[0, duration]`` is
    returned, else the candidate with the largest such minimum.

    Args:
        q0: Centre (n,) [rad], e.g. from :func:`adaptkin.model.starts.choose_start`.
        duration: Length of the run [s].
        amplitude: Peak excursion per joint [rad] of the first candidate (clipped to 90 % of the
            room to the limits).
    """
    regressor = KinematicRegressor(robot, parameters, task)
    lower, upper = active_limits(robot, task)
    J0 = regressor.evaluate(task.configuration(q0)).J_nominal
    target = min_sigma_ratio * float(np.linalg.svd(J0, compute_uv=False)[-1])
    best, best_sigma = None, -np.inf
    for attempt in range(attempts):
        candidate = JointExcitation(
            regressor,
            q0,
            amplitude=amplitude * 0.8**attempt,
            frequencies=frequencies,
            seed=seed + attempt,
            lower=lower,
            upper=upper,
        )
        sigma = float(sigma_min_along(candidate, duration).min())
        if sigma >= target:
            return candidate
        if sigma > best_sigma:
            best, best_sigma = candidate, sigma
    assert best is not None
    return best
