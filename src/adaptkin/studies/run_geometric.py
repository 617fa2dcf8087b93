r"""One study run of the full geometric model (``model = "offsets"`` or ``"full"``).

The run is :func:`adaptkin.arms.geometric_setup.geometric_arm_experiment` with the run's arm,
task, preset, perturbations (``perturb`` [m], ``perturb_angle`` [rad]), noise, seed and gains
(the arms' settings, :data:`adaptkin.arms.setup.ARM_SETTINGS`, with ``control_gain``,
``adaptation_gain``, ``learning_gain``, ``window`` and the gate ``outlier_ratio``): the
re-linearised estimator of :class:`adaptkin.control.geometric_controller.GeometricController`.
Its row has the columns of :data:`adaptkin.studies.run_one.RESULT_COLUMNS`, scored as for the
translation model where the model allows:

* ``n_params``: the parameters the controller estimates (the preset's, less those held on a
  tree); ``param_error_m``: ``max |theta(T) - theta_true|`` over them [m or rad] (the
  parameters of a nonlinear model are defined up to its invariances: the held-out error is the
  figure to compare);
* ``heldout_rms_mm``, ``heldout_nominal_mm``, ``time_to_*``: the held-out position RMS against
  the true arm (:func:`adaptkin.calibration.geometric_validation.held_out_rms`) on 200
  configurations seeded by the run's seed, every 0.05 s of ``theta(t)``;
* ``lambda_min_min``, ``lambda_min_final``: NaN (the full model's information is rebuilt as the
  estimate moves; its run record has none);
* ``damped_fraction``: steps whose computed ``sigma_min(Jhat)`` was below the threshold (steps
  certified above it record NaN and count as undamped).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from adaptkin.arms.geometric_pipeline import HELD_OUT
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.held_out import time_within
from adaptkin.arms.setup import ARM_SETTINGS
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.exceptions import AdaptkinError
from adaptkin.studies.run_one import run_robot, run_settings
from adaptkin.studies.run_spec import RunSpec

__all__ = ["geometric_scores"]

#: Step of the held-out RMS history [s].
_SCORE_STEP = 0.05


class GeometricRunTimeout(AdaptkinError):
    """A full-model study run took longer than its ``timeout``."""


def geometric_scores(run: RunSpec, start: float, levels: dict[str, float]) -> dict[str, Any]:
    """Build, run and score the full-model run (module docstring); ``start`` is the run's
    ``perf_counter`` origin for its timeout, ``levels`` the accuracies [m] whose time to reach
    is recorded (column name -> level).

    Raises:
        AdaptkinError: Unknown robot, bad task or selection, nothing identifiable, the timeout.
    """
    nominal = run_robot(run)
    settings = run_settings(run, ARM_SETTINGS)
    experiment = geometric_arm_experiment(
        nominal, run.frame or None, run.axes, run.joints or None, run.model,
        params=[p for p in run.params.split(",") if p] or None, perturb=run.perturb,
        perturb_angle=run.perturb_angle, seed=run.seed, duration=run.duration, rate=run.rate,
        noise_std=run.noise_std, settings=settings,
    )  # fmt: skip

    def deadline(t: float, q: np.ndarray, theta: np.ndarray) -> None:
        if time.perf_counter() - start > run.timeout:
            raise GeometricRunTimeout(
                f"stopped at {t / run.duration:.0%} of the run after the timeout of "
                f"{run.timeout:g} s"
            )

    result = experiment.run(callback=deadline)
    geometry, truth = experiment.geometry, experiment.theta_true
    Q = random_configurations(nominal, experiment.task, HELD_OUT, run.seed)
    grid = np.arange(0, result.t.size, max(1, int(round(_SCORE_STEP * run.rate))))
    rms = np.array([held_out_rms(geometry, result.theta[k], truth, Q) for k in grid])
    rows = np.array(experiment.task.rows)
    e = result.e[-1]
    columns = experiment.columns
    threshold = settings.singular_threshold
    sigma = result.sigma_min
    return {
        "n_params": int(len(columns)),
        "param_error_m": float(np.abs(result.theta[-1] - truth)[columns].max()),
        "heldout_rms_mm": held_out_rms(geometry, result.theta[-1], truth, Q) * 1e3,
        "heldout_nominal_mm": held_out_rms(geometry, np.zeros_like(truth), truth, Q) * 1e3,
        **{key: time_within(result.t[grid], rms, level) for key, level in levels.items()},
        "tracking_position_mm": float(np.linalg.norm(e[rows < 3])) * 1e3,
        "tracking_orientation_mrad": (
            float(np.linalg.norm(e[rows >= 3])) * 1e3 if (rows >= 3).any() else math.nan
        ),
        "lambda_min_min": math.nan,
        "lambda_min_final": math.nan,
        "damped_fraction": float(np.mean(np.isfinite(sigma) & (sigma < threshold))),
        "_finite": bool(np.isfinite(result.theta).all() and np.isfinite(result.e).all()),
    }
