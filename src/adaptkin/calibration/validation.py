r"""Validation report: nominal and calibrated models against the truth on held-out configurations.

Held-out configurations: ``samples`` seeded uniform draws of the active joints within their limits
(every other joint at ``task.q_locked``), with a seed distinct from the identifiability analysis'.
At each, the task frame's world position from a model is compared with the true arm's,

.. math::  \epsilon_k = \| p_{model}(q_k) - p_{true}(q_k) \| ,

on the task's position axes (the ones the sensor measures; the others are not identified),
and the report gives ``sqrt(mean eps_k^2)`` (RMS) and ``max eps_k``, in [mm], for the nominal and
the calibrated model, and the error of each identified combination ``beta_hat - beta_true`` [m].

This needs the truth, so it scores simulations; a physical arm is scored on a held-out measured
log instead (:func:`adaptkin.calibration.log_validation.validate_on_log`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

#: Seed offset of the held-out configurations (distinct from the analysis' seed).
HELD_OUT_SEED = 7919


@dataclass(frozen=True)
class ValidationReport:
    """Position errors against the truth, before and after calibration.

    Attributes:
        samples: Number of held-out configurations.
        rms_nominal_mm, max_nominal_mm: Nominal model's position error [mm].
        rms_calibrated_mm, max_calibrated_mm: Calibrated model's position error [mm].
        parameter_names: Identified (base) parameters.
        parameter_error: ``beta_hat - beta_true`` (rank,) [m]; NaN where the truth is unknown.
    """

    samples: int
    rms_nominal_mm: float
    max_nominal_mm: float
    rms_calibrated_mm: float
    max_calibrated_mm: float
    parameter_names: list[str]
    parameter_error: np.ndarray

    def to_dict(self) -> dict[str, object]:
        """JSON-ready values (``validation.json``)."""
        return {
            "samples": self.samples,
            "position_rms_mm": {
                "nominal": self.rms_nominal_mm,
                "calibrated": self.rms_calibrated_mm,
            },
            "position_max_mm": {
                "nominal": self.max_nominal_mm,
                "calibrated": self.max_calibrated_mm,
            },
            "parameter_error_m": dict(
                zip(self.parameter_names, self.parameter_error.tolist(), strict=True)
            ),
        }

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        return [
            f"held-out configurations: {self.samples}",
            f"position error nominal:    RMS {self.rms_nominal_mm:.4g} mm, "
            f"max {self.max_nominal_mm:.4g} mm",
            f"position error calibrated: RMS {self.rms_calibrated_mm:.4g} mm, "
            f"max {self.max_calibrated_mm:.4g} mm",
            "max |identified combination error|: "
            f"{np.nanmax(np.abs(self.parameter_error)) if self.parameter_error.size else 0:.3e} m",
        ]


def truth_position_errors(
    model_robot: Robot,
    true_robot: Robot,
    frame: str,
    configurations: np.ndarray,
    axes: Sequence[int] = (0, 1, 2),
) -> np.ndarray:
    """``|p_model(q_k) - p_true(q_k)|`` (K,) [m] of ``frame`` on world ``axes`` (0-2)."""
    model_id, true_id = model_robot.frame_id(frame), true_robot.frame_id(frame)
    rows = list(axes)
    return np.array(
        [
            np.linalg.norm(
                (model_robot.frame_position(q, model_id) - true_robot.frame_position(q, true_id))[
                    rows
                ]
            )
            for q in configurations
        ]
    )


def validate_against_truth(
    nominal: Robot,
    calibrated: Robot,
    true_robot: Robot,
    task: Task,
    parameter_names: Sequence[str] = (),
    beta_hat: Sequence[float] | np.ndarray = (),
    beta_true: Sequence[float] | np.ndarray | None = None,
    samples: int = 200,
    seed: int = 0,
) -> ValidationReport:
    """Compare nominal and calibrated models with the true arm on held-out configurations.

    Args:
        nominal: Nominal robot.
        calibrated: Calibrated robot (e.g. :meth:`adaptkin.arms.setup.ArmSetup.calibrated_robot`).
        true_robot: The true arm.
        task: Gives the frame, the active joints and the locked configuration.
        parameter_names: Names of the identified combinations.
        beta_hat: Their estimate (rank,) [m].
        beta_true: Their true values (rank,) [m], if known.
        samples: Held-out configurations.
        seed: Seed (offset by :data:`HELD_OUT_SEED`).
    """
    configurations = random_configurations(nominal, task, samples, seed + HELD_OUT_SEED)
    rows = [r for r in task.rows if r < 3]
    nominal_errors = (
        truth_position_errors(nominal, true_robot, task.frame, configurations, rows) * 1e3
    )
    calibrated_errors = (
        truth_position_errors(calibrated, true_robot, task.frame, configurations, rows) * 1e3
    )
    beta_hat = np.asarray(beta_hat, dtype=float)
    error = (
        np.full(beta_hat.shape, np.nan)
        if beta_true is None
        else beta_hat - np.asarray(beta_true, dtype=float)
    )
    return ValidationReport(
        samples=samples,
        rms_nominal_mm=float(np.sqrt(np.mean(nominal_errors**2))),
        max_nominal_mm=float(nominal_errors.max()),
        rms_calibrated_mm=float(np.sqrt(np.mean(calibrated_errors**2))),
        max_calibrated_mm=float(calibrated_errors.max()),
        parameter_names=list(parameter_names),
        parameter_error=error,
    )
