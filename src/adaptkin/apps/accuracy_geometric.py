r"""Accuracy of the full geometric model online, per excitation: the rows of the ``ur5_full``
case in ``adaptkin accuracy --excitations``.

One seeded run of :func:`adaptkin.arms.geometric_setup.geometric_arm_experiment` (the case's
arm, task and preset, the true arm perturbed as there) gives ``theta(t)``; its held-out position
RMS against the true arm (:func:`adaptkin.calibration.geometric_validation.held_out_rms`) is
taken every 0.25 s on :data:`~adaptkin.arms.geometric_pipeline.HELD_OUT` seeded configurations
within the joint limits (seed ``seed + HELD_OUT_SEED``, as ``adaptkin simulate --model full``),
and the time after which it stays below :data:`adaptkin.apps.accuracy.WITHIN` (0.1 mm). The
batch fit of the same model on the run's own samples
(:func:`adaptkin.calibration.geometric_fit.fit_geometry`, the orientation rows of a pose task
with the run's weight) is scored the same way: ``heldout_rms_ratio`` is online / batch at the
end, the comparison of the online estimator with its batch counterpart on the same data.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from adaptkin.apps.accuracy import WITHIN, time_within
from adaptkin.arms.cases import CASES, COMPLIANT_CASES, GEOMETRIC_CASES
from adaptkin.arms.geometric_pipeline import HELD_OUT, HELD_OUT_SEED
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.geometric_experiment import GeometricRun

__all__ = ["geometric_accuracy_run"]

#: Time between the held-out scores of ``theta(t)`` [s].
SCORE_INTERVAL = 0.25


def _largest_after(run: GeometricRun, columns: list[int], after: float, duration: float) -> float:
    """The largest norm of the tracking error's ``columns`` from ``after`` [s] on (NaN for a
    run no longer than ``after`` or without those rows)."""
    if duration <= after or not columns:
        return float("nan")
    return float(np.linalg.norm(run.e[run.t >= after][:, columns], axis=1).max())


def geometric_accuracy_run(
    name: str,
    noise_std: float,
    seed: int,
    duration: float,
    rate: float = 1000.0,
    excitation: str = "default",
    online_parameters: str = "identifiable",
) -> dict[str, Any]:
    """One seeded full-model run of case ``name`` of
    :data:`adaptkin.arms.cases.GEOMETRIC_CASES`: the online estimate's held-out RMS at the end
    and the time it is within 0.1 mm, and the batch fit's on the same samples (keys as
    :func:`adaptkin.apps.accuracy.accuracy_run`, and ``online_parameters`` and ``n_estimated``,
    the parameters the controller estimated).

    Raises:
        InvalidArgument: ``name`` is not a full-model case.
    """
    if name not in GEOMETRIC_CASES:
        raise InvalidArgument(
            "case", f"unknown full-model case {name!r}; valid: {', '.join(GEOMETRIC_CASES)}"
        )
    robot_name, frame, axes, joints = CASES[name]
    nominal = load_robot(robot_name)
    experiment = geometric_arm_experiment(
        nominal, frame, axes, joints, GEOMETRIC_CASES[name], seed=seed, duration=duration,
        rate=rate, noise_std=noise_std, excitation=excitation, online_parameters=online_parameters,
        true_compliance=COMPLIANT_CASES.get(name), compliance=name in COMPLIANT_CASES,
    )  # fmt: skip
    start = time.perf_counter()
    run = experiment.run()
    online_seconds = time.perf_counter() - start
    geometry, truth, arm = experiment.geometry, experiment.theta_true, experiment.true_geometry
    Q = random_configurations(nominal, experiment.task, HELD_OUT, seed + HELD_OUT_SEED)
    grid = np.arange(0, run.t.size, max(1, int(round(SCORE_INTERVAL * rate))))
    rms = np.array([held_out_rms(geometry, run.theta[k], truth, Q, arm) for k in grid])
    final = held_out_rms(geometry, run.theta[-1], truth, Q, arm)
    rows = list(experiment.task.rows)
    position = [k for k, r in enumerate(rows) if r < 3]
    orientation = [k for k, r in enumerate(rows) if r >= 3]
    start = time.perf_counter()
    settings = FitSettings(orientation_weight=experiment.orientation_weight)
    fit = fit_geometry(geometry, run.q, run.x, run.R if orientation else None, settings)
    batch_seconds = time.perf_counter() - start
    batch = held_out_rms(geometry, fit.theta, truth, Q, arm)
    nan = float("nan")
    return {
        "case": name,
        "noise_mm": noise_std * 1e3,
        "seed": seed,
        "duration_s": duration,
        "n_params": geometry.size,
        "online_parameters": online_parameters,
        "n_estimated": len(experiment.columns),
        "estimator": "sum",
        "excitation": excitation,
        "param_error_online_m": float(np.abs(run.theta[-1] - truth).max()),
        "param_error_batch_m": float(np.abs(fit.theta - truth).max()),
        "heldout_rms_online_mm": final * 1e3,
        "heldout_rms_batch_mm": batch * 1e3,
        "heldout_rms_nominal_mm": held_out_rms(geometry, np.zeros_like(truth), truth, Q) * 1e3,
        "heldout_rms_truth_mm": 0.0,
        "time_within_0.1mm_s": time_within(run.t[grid], rms, WITHIN),
        # the largest tracking errors once the start's transient is over (t >= 2 s)
        "tracking_error_max_after_2s_mm": _largest_after(run, position, 2.0, duration) * 1e3,
        "tracking_error_orientation_max_after_2s_mrad": (
            _largest_after(run, orientation, 2.0, duration) * 1e3
        ),
        # NaN where every step's Jacobian was certified above the damping threshold
        "sigma_min_jhat_min": (
            float(np.nanmin(run.sigma_min)) if np.isfinite(run.sigma_min).any() else float("nan")
        ),
        "online_run_wall_s": online_seconds,
        "batch_wall_s": batch_seconds,
        "param_error_ratio": nan,  # parameters: representatives of combinations, not compared
        "heldout_rms_ratio": final / batch if batch > 0 else nan,
    }
