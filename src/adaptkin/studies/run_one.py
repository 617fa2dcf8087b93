r"""One study run: a seeded simulation of an arm identification, scored against its true arm.

(The full geometric model's runs, ``model = "offsets" | "full"``: :mod:`adaptkin.studies.
run_geometric`, the same columns.)

:func:`run_one` is a pure function of its :class:`~adaptkin.studies.run_spec.RunSpec`: it loads
the arm by name or path, builds the experiment with :func:`adaptkin.arms.setup.arm_experiment`
(identifiability analysis, base parameters, true arm perturbed by ``perturb``, start, reachable
excitation; the controller settings of ``estimator``,
:data:`adaptkin.arms.pipeline.INFORMATION_SETTINGS`, with the run's gains, window and gate),
runs it and returns one row: every input, then

========================  ===================================================================
column                    meaning [unit]
========================  ===================================================================
``run_id``                :attr:`RunSpec.run_id`
``n_params``              base parameters estimated (the identifiable combinations)
``param_error_m``         final identified-combination error ``max |beta(T) - beta_true|`` [m]
``heldout_rms_mm``        held-out position RMS of ``beta(T)`` against the true arm [mm]
``heldout_nominal_mm``    the same of the nominal model [mm]
``time_to_1mm_s``         time after which the held-out RMS of ``phihat(t)`` stays <= 1 mm [s]
``time_to_100um_s``       ... <= 0.1 mm [s]
``time_to_10um_s``        ... <= 0.01 mm [s] (NaN: not reached by the end)
``tracking_position_mm``  final ``|e|`` on the position rows of the tracking error (4) [mm]
``tracking_orientation_mrad``  final ``|e|`` on its orientation rows [mrad] (NaN: none)
``lambda_min_min``        smallest ``lambda_min(S)`` over the second half of the run
``lambda_min_final``      ``lambda_min(S)`` at the end
``damped_fraction``       fraction of steps whose ``sigma_min(Jhat)`` was below the
                          settings' ``singular_threshold`` (control law (6) damped)
``wall_s``                wall time of the run (set-up, simulation, scoring) [s]
``error``                 "" for a run that finished; else the exception, a divergence or the
                          timeout, as ``Type: message`` (the result columns are then NaN)
========================  ===================================================================

The held-out RMS is :class:`adaptkin.arms.held_out.HeldOut` on 200 configurations seeded by the
run's seed (exact: the model is linear in the estimate), evaluated every 0.05 s of ``phihat(t)``
for the times to reach an accuracy. Nothing here raises: every exception becomes the row's
``error``.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import replace
from typing import Any

import numpy as np

from adaptkin.arms.excitation import ARM_FREQUENCIES
from adaptkin.arms.held_out import held_out, time_within
from adaptkin.arms.pipeline import INFORMATION_SETTINGS
from adaptkin.arms.setup import ArmSetup, arm_experiment, load_robot
from adaptkin.control.settings import ControllerSettings
from adaptkin.exceptions import AdaptkinError
from adaptkin.model.robot import Robot
from adaptkin.studies.run_spec import RunSpec

__all__ = [
    "ACCURACY_LEVELS",
    "DIVERGED_M",
    "RESULT_COLUMNS",
    "RunTimeout",
    "build_setup",
    "run_one",
    "run_robot",
    "run_settings",
]

#: Accuracies [m] whose time to reach is recorded, with their column names.
ACCURACY_LEVELS = {"time_to_1mm_s": 1e-3, "time_to_100um_s": 1e-4, "time_to_10um_s": 1e-5}
#: A final position tracking error above this [m] marks the run as diverged.
DIVERGED_M = 1.0
#: Result columns of a row and their types (besides the inputs), in order.
RESULT_COLUMNS: dict[str, type] = {
    "run_id": str,
    "n_params": int,
    "param_error_m": float,
    "heldout_rms_mm": float,
    "heldout_nominal_mm": float,
    **dict.fromkeys(ACCURACY_LEVELS, float),
    "tracking_position_mm": float,
    "tracking_orientation_mrad": float,
    "lambda_min_min": float,
    "lambda_min_final": float,
    "damped_fraction": float,
    "wall_s": float,
    "error": str,
}
#: Step of the held-out RMS history [s].
_SCORE_STEP = 0.05


class RunTimeout(AdaptkinError):
    """A study run took longer than its ``timeout``."""


def run_robot(run: RunSpec) -> Robot:
    """The nominal robot of ``run``: its catalogue name or URDF path, with its package folders.

    Raises:
        AdaptkinError: Unknown robot, or a URDF that cannot be read.
    """
    dirs = tuple(d for d in run.package_dirs.split(",") if d)
    if run.robot:
        return load_robot(run.robot, package_dirs=dirs)
    return load_robot(urdf=run.urdf, package_dirs=dirs)


def run_settings(run: RunSpec, base: ControllerSettings) -> ControllerSettings:
    """``base`` with the run's gains, window and residual gate."""
    return replace(
        base,
        control_gain=run.control_gain,
        adaptation_gain=run.adaptation_gain,
        learning_gain=run.learning_gain,
        window=run.window,
        outlier_ratio=run.outlier_ratio or None,
    )


def build_setup(run: RunSpec) -> ArmSetup:
    """The experiment of ``run``, built but not run (what :func:`run_one` runs).

    Raises:
        AdaptkinError: Unknown robot, bad task or selection, nothing identifiable.
    """
    nominal = run_robot(run)
    settings = run_settings(run, INFORMATION_SETTINGS[run.estimator])
    setup = arm_experiment(
        nominal,
        frame=run.frame or None,
        axes=run.axes,
        joints=run.joints or None,
        params=[p for p in run.params.split(",") if p] or None,
        perturb=run.perturb,
        seed=run.seed,
        duration=run.duration,
        rate=run.rate,
        noise_std=run.noise_std,
        settings=settings,
        amplitude=run.amplitude,
        frequencies=tuple(f * run.frequency_scale for f in ARM_FREQUENCIES),
    )
    rng = np.random.default_rng([run.seed, 2])
    p = len(setup.parameters)
    phi_initial = setup.parameters.nominal + run.initial_error * rng.standard_normal(p)
    setup.experiment = replace(
        setup.experiment,
        phi_initial=phi_initial,
        glitch_rate=run.glitch_rate,
        glitch_size=run.glitch_size,
    )
    return setup


def _deadline(run: RunSpec, start: float) -> Any:
    """A progress callback that raises :class:`RunTimeout` once ``run.timeout`` has passed."""

    def check(fraction: float) -> None:
        if time.perf_counter() - start > run.timeout:
            raise RunTimeout(
                f"stopped at {fraction:.0%} of the run after the timeout of {run.timeout:g} s"
            )

    return check


def _scores(run: RunSpec, setup: ArmSetup, start: float) -> dict[str, Any]:
    result = setup.experiment.run(progress=_deadline(run, start))
    beta_true, beta = setup.beta_true, result.phi_final
    scorer = held_out(setup, seed=run.seed)
    grid = np.arange(0, result.t.size, max(1, int(round(_SCORE_STEP * run.rate))))
    rms = scorer.rms(result.phi_hat[grid])
    rows = np.array(setup.task.rows)
    e = result.e[-1]
    late = result.t >= result.t[-1] / 2
    threshold = setup.experiment.settings.singular_threshold
    scores: dict[str, Any] = {
        "n_params": len(setup.parameters),
        "param_error_m": float(np.abs(beta - beta_true).max()),
        "heldout_rms_mm": float(scorer.rms(beta)) * 1e3,
        "heldout_nominal_mm": float(scorer.rms(setup.parameters.nominal)) * 1e3,
        **{key: time_within(result.t[grid], rms, level) for key, level in ACCURACY_LEVELS.items()},
        "tracking_position_mm": float(np.linalg.norm(e[rows < 3])) * 1e3,
        "tracking_orientation_mrad": (
            float(np.linalg.norm(e[rows >= 3])) * 1e3 if (rows >= 3).any() else math.nan
        ),
        "lambda_min_min": float(result.lambda_min[late].min()),
        "lambda_min_final": float(result.lambda_min[-1]),
        "damped_fraction": float(np.mean(result.sigma_min < threshold)),
    }
    finite = bool(np.isfinite(result.phi_hat).all() and np.isfinite(result.e).all())
    return _diverged(scores, finite)


def _diverged(scores: dict[str, Any], finite: bool) -> dict[str, Any]:
    """``scores`` with ``error`` set when the run diverged (non-finite, or the final position
    tracking error above :data:`DIVERGED_M`)."""
    if not finite or scores["tracking_position_mm"] > DIVERGED_M * 1e3:
        scores["error"] = (
            f"Diverged: final position tracking error {scores['tracking_position_mm']:.4g} mm "
            f"(limit {DIVERGED_M * 1e3:g} mm)"
            if finite
            else "Diverged: non-finite estimate or tracking error"
        )
    return scores


def empty_row(run: RunSpec, error: str, wall_s: float = math.nan) -> dict[str, Any]:
    """The row of a run without results: its inputs, NaN results and ``error``."""
    row: dict[str, Any] = run.inputs()
    for key, kind in RESULT_COLUMNS.items():
        row[key] = math.nan if kind is float else (-1 if kind is int else "")
    row.update(run_id=run.run_id, wall_s=wall_s, error=error)
    return row


def run_one(run: RunSpec) -> dict[str, Any]:
    """Run one study run and return its row (inputs and :data:`RESULT_COLUMNS`); never raises.

    Args:
        run: The run's inputs.

    Returns:
        The row: ``run.inputs()``, ``run_id``, the scores, ``wall_s`` and ``error`` ("" when the
        run finished; otherwise ``Type: message`` of the exception, a divergence or the timeout,
        with NaN scores, or the scores of a diverged run).
    """
    start = time.perf_counter()
    try:
        if run.model == "translations":
            scores = _scores(run, build_setup(run), start)
        else:  # the full geometric model (adaptkin.studies.run_geometric)
            from adaptkin.studies.run_geometric import geometric_scores

            scores = geometric_scores(run, start, ACCURACY_LEVELS)
            scores = _diverged(scores, scores.pop("_finite"))
    except Exception as error:  # every failure is a row, never a lost study
        message = f"{type(error).__name__}: {error}"
        if not isinstance(error, AdaptkinError):
            message += " | " + traceback.format_exc(limit=-3).replace("\n", " ")[-600:]
        return empty_row(run, message, time.perf_counter() - start)
    row = empty_row(run, "")
    row.update(scores)
    row["wall_s"] = time.perf_counter() - start
    return row
