"""The predicted accuracy beside the measured one in the reports of ``adaptkin simulate`` and
``adaptkin identify``: one console line, and ``prediction.json`` in ``--out`` (the other
files stay what the library functions write).

* ``simulate``: the prediction for batch least squares on every measured sample of the run
  (noise ``--noise``), over the held-out configurations of ``validation.json`` (the same seed),
  beside the online estimate's measured held-out error against the true arm.
* ``simulate --model offsets|full``: the same for the full model's batch fit on the run, beside
  its measured held-out error (``held_out["batch"]``).
* ``identify`` (translation model): the noise is the batch fit's residual standard deviation;
  with ``--validate`` the held-out configurations are the held-out log's, and the predicted
  figure is the measured residual's, ``sqrt(e_held^2 + m sigma^2)`` (model error plus the
  held-out measurements' own noise, ``m`` position axes); without, 200 random configurations
  of the logged joints.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.information import (
    GeometricJacobian,
    TranslationJacobian,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.log_identification import full_configurations
from adaptkin.calibration.validation import HELD_OUT_SEED
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


def _write(out: Path, keys: dict[str, Any]) -> None:
    (out / "prediction.json").write_text(json.dumps(keys, indent=2))


def simulation_prediction(setup: Any, simulation: Any, noise_std: float, out: Path) -> str:
    """The line for ``simulate`` (an :class:`adaptkin.arms.pipeline.ArmSimulation` of
    ``setup``); writes ``predicted_held_out_rms_m`` and ``measured_held_out_rms_m`` into
    ``prediction.json``."""
    result, task = simulation.result, setup.task
    measured = simulation.validation.rms_calibrated_mm * 1e-3
    rows = [k for k, r in enumerate(task.rows) if r < 3]
    Q = result.q[np.all(np.isfinite(result.x[:, rows]), axis=1)]
    if noise_std > 0 and len(Q):
        model = TranslationJacobian(setup.nominal, setup.parameters, task)
        Q_held = random_configurations(
            setup.nominal, task, simulation.validation.samples,
            setup.experiment.seed + HELD_OUT_SEED,
        )  # fmt: skip
        prediction = predict_accuracy(model, Q, noise_std, Q_held, np.arange(len(setup.parameters)))
        predicted = prediction.held_out_rms
        extra = prediction.to_dict()
    else:
        predicted, extra = 0.0, {}
    _write(
        out,
        {"predicted_held_out_rms_m": predicted, "measured_held_out_rms_m": measured,
         "predicted_accuracy": extra},
    )  # fmt: skip
    return (
        f"held-out position error: measured {measured * 1e3:.4g} mm (online estimate), "
        f"predicted {predicted * 1e3:.4g} mm (batch least squares on the {len(Q)} measured "
        f"samples, noise {noise_std * 1e3:.4g} mm)"
    )


def identification_prediction(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    ident: Any,
    log: MeasurementLog,
    held_out_log: MeasurementLog | None,
    measured_rms: float | None,
    out: Path,
) -> str:
    """The line for ``identify`` (an :class:`adaptkin.calibration.log_identification.
    Identification` from ``log``); writes the prediction into ``prediction.json``."""

    def measured_configurations(source: MeasurementLog) -> np.ndarray:
        x = source.x[:, [source.axes.index(a) for a in task.axes]][:, task.position_rows]
        return full_configurations(task, source, robot)[np.all(np.isfinite(x), axis=1)]

    sigma = float(ident.absolute_fit.sigma)
    model = TranslationJacobian(robot, parameters, task)
    Q = measured_configurations(log)
    columns = structural_columns(model.jacobians(Q))
    if held_out_log is None:
        Q_held = random_configurations(robot, task, 200, HELD_OUT_SEED)
    else:
        Q_held = measured_configurations(held_out_log)
    if not (np.isfinite(sigma) and sigma > 0):
        return "predicted accuracy: not available (no residual to estimate the noise from)"
    prediction = predict_accuracy(model, Q, sigma, Q_held, columns)
    m = len(model.rows)
    residual = float(np.sqrt(prediction.held_out_rms**2 + m * sigma**2))
    keys = prediction.to_dict()
    keys["predicted_held_out_residual_rms_m"] = residual if measured_rms is not None else None
    keys["measured_held_out_residual_rms_m"] = measured_rms
    _write(out, keys)
    if measured_rms is None:
        return (
            f"predicted held-out position error: {prediction.held_out_rms * 1e3:.4g} mm RMS over "
            f"200 random configurations (noise {sigma * 1e3:.4g} mm, the fit's residual std)"
        )
    return (
        f"held-out residual RMS: measured {measured_rms * 1e3:.4g} mm, predicted "
        f"{residual * 1e3:.4g} mm (model error {prediction.held_out_rms * 1e3:.4g} mm and the "
        f"held-out noise; noise {sigma * 1e3:.4g} mm, the fit's residual std)"
    )


def geometric_simulation_prediction(simulation: Any, noise_std: float, out: Path) -> str:
    """The line for ``simulate --model offsets|full`` (an :class:`adaptkin.arms.
    geometric_pipeline.GeometricSimulation`): the prediction for the batch fit on every sample
    of the run (orientation noise as the experiment's), linearised at the true ``theta``, over
    200 random configurations drawn like the validation's (another draw of the same law);
    writes ``predicted_held_out_rms_m`` and ``measured_held_out_rms_m`` into
    ``prediction.json``."""
    experiment, run = simulation.experiment, simulation.run
    measured = simulation.held_out.get("batch")
    if noise_std <= 0:
        predicted = 0.0
    else:
        task = experiment.task
        sigma_R = experiment.orientation_noise_std
        if sigma_R is None:
            sigma_R = noise_std / experiment.orientation_weight
        model = GeometricJacobian(experiment.geometry, run.theta_true, task.has_orientation)
        Q_held = random_configurations(experiment.geometry.robot, task, 200, HELD_OUT_SEED)
        predicted = predict_accuracy(
            model, run.q, noise_std, Q_held, None, sigma_R if task.has_orientation else None
        ).held_out_rms
    _write(out, {"predicted_held_out_rms_m": predicted, "measured_held_out_rms_m": measured})
    shown = "not run" if measured is None else f"{measured * 1e3:.4g} mm"
    return (
        f"held-out error of the batch fit on the run: measured {shown}, predicted "
        f"{predicted * 1e3:.4g} mm ({len(run.q)} samples, noise {noise_std * 1e3:.4g} mm)"
    )
