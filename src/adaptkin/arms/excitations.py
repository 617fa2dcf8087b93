r"""The excitations ``adaptkin simulate --excitation`` offers, built for an arm's task.

* ``default``: the reachable joint multi-sine (:func:`adaptkin.arms.excitation.
  reachable_excitation`);
* ``designed``: a joint Fourier series optimised offline for the information of the identified
  combinations (:func:`adaptkin.arms.excitation_design.design_excitation`);
* ``active``: the designed one with, on each 0.5 s segment, a deviation chosen during the run
  from the estimator's information (:class:`adaptkin.arms.active_excitation.ActiveExcitation`;
  for the full geometric model, that information re-linearised at the current estimate,
  :class:`adaptkin.arms.active_information.GeometricSource`).

Unless given, the designed and active excitations keep the limits of the default one: every
joint's velocity and acceleration at most the default's peak on that joint over the run (and
the URDF's velocity limit), positions within the URDF's limits and ``q0 +- pi``; so comparisons
are at equal velocity limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from adaptkin.arms.active_excitation import ActiveExcitation
from adaptkin.arms.active_information import InformationSource
from adaptkin.arms.excitation import ARM_FREQUENCIES, reachable_excitation
from adaptkin.arms.excitation_design import (
    ExcitationDesign,
    design_excitation,
    excitation_limits,
    held_out_weight,
)
from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.trajectories import JointExcitation, Trajectory

__all__ = ["EXCITATIONS", "build_excitation", "peak_motion"]

#: Names of the excitations.
EXCITATIONS = ("default", "designed", "active")

#: Designs made in this process, by everything they depend on (a design takes seconds to a
#: minute; the accuracy study asks for the same one at every noise level).
_DESIGNS: dict[tuple, ExcitationDesign] = {}


def peak_motion(
    trajectory: JointExcitation, duration: float, step: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """Peak ``|qdot|`` [rad/s] and ``|qddot|`` [rad/s^2] per joint (n,) of a joint excitation
    over ``[0, duration]`` (accelerations by differences of the velocity over ``step`` [s])."""
    times = np.arange(0.0, duration + step / 2, step)
    velocity = np.array([trajectory.joint_sample(float(t))[1] for t in times])
    acceleration = np.diff(velocity, axis=0) / step
    return np.abs(velocity).max(axis=0), np.abs(acceleration).max(axis=0)


def build_excitation(
    kind: str,
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    q0: np.ndarray,
    duration: float,
    seed: int = 0,
    rate: float = 1000.0,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    active_criterion: str = "heldout",
    amplitude: float = 0.6,
    frequencies: Sequence[float] = ARM_FREQUENCIES,
    information: GeometricInformation | None = None,
    active_source: InformationSource | None = None,
) -> Trajectory:
    """The excitation ``kind`` of :data:`EXCITATIONS` (module docstring).

    Args:
        kind: ``default``, ``designed`` or ``active``.
        robot, parameters, task: Nominal robot, estimated parameters, task.
        q0: Start (n,) [rad].
        duration: Run length [s].
        seed: Seed of the default excitation's phases, the design's starts, the active
            candidates.
        rate: Control rate [Hz] (the active choice predicts the information of a segment).
        velocity, acceleration: Limits [rad/s], [rad/s^2] (scalar or (n,)) instead of the
            default excitation's peaks.
        active_criterion: The active choice's criterion, ``heldout`` or ``lambda_min``
            (:class:`~adaptkin.arms.active_excitation.ActiveExcitation`).
        amplitude: Peak joint excursion [rad] of the default excitation
            (:func:`~adaptkin.arms.excitation.reachable_excitation`; the designed ones keep its
            peak speed and acceleration).
        frequencies: Its base frequencies [Hz].
        information: Design for this model's information instead of the translations' (the
            full geometric model's, :class:`~adaptkin.arms.excitation_geometric.
            GeometricInformation`); ``designed`` and ``active`` (its base).
        active_source: The active choice's information (default the translations',
            :class:`~adaptkin.arms.active_information.TranslationSource`); for the full model,
            :class:`~adaptkin.arms.active_information.GeometricSource`.

    Raises:
        InvalidArgument: Unknown ``kind``.
    """
    if kind not in EXCITATIONS:
        raise InvalidArgument(
            "excitation", f"must be one of {', '.join(EXCITATIONS)}, got {kind!r}"
        )
    default = reachable_excitation(
        robot, parameters, task, q0, duration, seed, amplitude, frequencies
    )
    if kind == "default":
        return default
    peak_velocity, peak_acceleration = peak_motion(default, duration)
    urdf = excitation_limits(robot, task, q0)
    limits = excitation_limits(
        robot, task, q0,
        velocity=np.minimum(peak_velocity, urdf.velocity) if velocity is None else velocity,
        acceleration=peak_acceleration if acceleration is None else acceleration,
    )  # fmt: skip
    key = (
        str(robot.urdf_path), robot.model.nq, tuple(parameters.names), task.frame, task.axes,
        task.joints, np.asarray(q0, float).tobytes(), limits.velocity.tobytes(),
        limits.acceleration.tobytes(), limits.lower.tobytes(), limits.upper.tobytes(), seed,
        parameters.nominal.tobytes(), None if information is None else information.key,
    )  # fmt: skip
    design = _DESIGNS.get(key)
    if design is None:
        extra: dict[str, Any] = (
            {} if information is None else {"source": information, "weight": information.weight}
        )
        design = _DESIGNS[key] = design_excitation(
            robot, parameters, task, q0, limits, seed=seed, **extra
        )
    if kind == "designed":
        return design.trajectory
    regressor = KinematicRegressor(robot, parameters, task)
    J0 = regressor.evaluate(task.configuration(q0)).J_nominal
    margin = (0.3 * float(np.linalg.svd(J0, compute_uv=False)[-1])) ** 2
    weight = None if active_source is not None else (
        held_out_weight(robot, parameters, task, seed=seed)
    )  # fmt: skip
    return ActiveExcitation(
        regressor, design.trajectory, limits, rate=rate, margin=margin, seed=seed,
        criterion=active_criterion, weight=weight, source=active_source,
    )  # fmt: skip
