r"""Held-out check of a translation-model calibration on another measured log.

:func:`validate_on_log` scores models ``phi`` on a log by the position error
``||x_measured - x_model(q)||`` [m] of each measured sample (:func:`log_position_errors`), as
RMS and maximum. (Against the true arm of a simulation, on random configurations:
:func:`adaptkin.calibration.validation.validate_against_truth`.)
"""

from __future__ import annotations

import numpy as np

from adaptkin.exceptions import LogFormatError
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.batch_regressor import BatchRegressor
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["full_configurations", "log_position_errors", "rms", "validate_on_log"]


def full_configurations(task: Task, log: MeasurementLog, robot: Robot) -> np.ndarray:
    """Full configurations (K, nq) from the log's joints (others locked at ``task.q_locked``;
    :meth:`adaptkin.model.robot.Robot.configurations`)."""
    order = [log.joints.index(j) for j in task.joints]
    return robot.configurations(task.joints, log.q[:, order], task.q_locked)


def log_position_errors(
    robot: Robot, parameters: ParameterSet, task: Task, phi: np.ndarray, log: MeasurementLog
) -> np.ndarray:
    """Norm of ``x_measured - x_model(q)`` on the position axes at each measured sample [m]."""
    model_robot = parameters.apply(robot, phi)
    twin = ParameterSet(model_robot, parameters.names)
    regressor = KinematicRegressor(model_robot, twin, task)
    q_full = full_configurations(task, log, robot)
    pos = task.position_rows
    x = log.x[:, [log.axes.index(a) for a in task.axes]]
    measured = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    batch = BatchRegressor(regressor)
    errors = np.empty(len(measured))
    for rows, x_model, _, _ in batch.chunks(q_full[measured]):
        errors[rows] = np.linalg.norm((x[measured[rows]] - x_model)[:, pos], axis=1)
    return errors


def rms(values: np.ndarray) -> float:
    """Root mean square [same unit]."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")


def validate_on_log(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    models: dict[str, np.ndarray],
    log: MeasurementLog,
) -> dict[str, dict[str, float]]:
    """Position RMS and max error [m] of each model on a held-out log (measured samples)."""
    result = {}
    for name, phi in models.items():
        errors = log_position_errors(robot, parameters, task, phi, log)
        if not len(errors):
            raise LogFormatError(
                str(log.path or "held-out log"),
                [f"no sample with a measurement of {','.join(task.axes)} to validate on"],
            )
        result[name] = {"rms": rms(errors), "max": float(errors.max()), "samples": len(errors)}
    return result
