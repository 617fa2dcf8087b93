r"""The measured side of a posture comparison: seeded simulated calibrations of a design
(:mod:`adaptkin.apps.plan_peer`).

For each seed ``s``: a true arm (translation model: every chain origin translation perturbed
by :data:`PERTURB` [m], :func:`adaptkin.arms.setup.perturbed_robot`; full model:
:func:`adaptkin.arms.geometric_setup.perturbation`, :data:`PERTURB` [m], [rad] scaled per
kind), Gaussian noise at the design's postures (seeded ``s + NOISE_SEED``; with the candidate
indices, the noise of every candidate is drawn and each design takes its own, so that designs
sharing a posture share its noise), the batch fit (linear least squares on the base
parameters; for the full model :func:`adaptkin.calibration.geometric_fit.fit_geometry`, no
priors, no rejection), and the RMS over the held-out configurations of the distance to the true
arm's point, ``e_s`` [m]. Seeds pair designs: :func:`paired_difference` is the mean and
standard error of ``e_s(a) - e_s(b)``.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.information import (
    GeometricJacobian,
    MeasurementJacobian,
    TranslationJacobian,
)
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["NOISE_SEED", "PERTURB", "measured_held_out", "paired_difference"]

#: Seed offset of the simulated measurements' noise.
NOISE_SEED = 31337
#: Standard deviation of the simulated true arms' errors [m], [rad] (also the prior of the
#: ``adaptkin-prior`` design of :mod:`adaptkin.apps.plan_peer`).
PERTURB = (0.005, 0.005)


def measured_held_out(
    robot: Robot,
    task: Task,
    model: MeasurementJacobian,
    Q: np.ndarray,
    Q_held: np.ndarray,
    noise_std: float,
    seeds: int,
    chosen: np.ndarray | None = None,
    pool: int | None = None,
) -> np.ndarray:
    """Held-out RMS [m] against the true arm of the batch fit on ``Q``, one per seed (module
    docstring). With ``chosen`` (the indices of ``Q`` among ``pool`` candidates), each seed
    draws the noise of every candidate and ``Q`` gets that of its own: designs sharing a
    posture share its noise."""
    out = []
    rows = len(model.rows) if isinstance(model, TranslationJacobian) else 3
    for seed in range(seeds):
        rng = np.random.default_rng(seed + NOISE_SEED)
        if chosen is None or pool is None:
            noise = rng.normal(0.0, noise_std, (len(Q), rows))
        else:
            noise = rng.normal(0.0, noise_std, (int(pool), rows))[np.asarray(chosen, dtype=int)]
        if isinstance(model, TranslationJacobian):
            out.append(_translation_trial(robot, task, model, Q, Q_held, seed, noise))
        elif isinstance(model, GeometricJacobian):
            out.append(_geometric_trial(model, Q, Q_held, seed, noise))
        else:  # pragma: no cover - the two models of measurement_model
            raise TypeError(type(model).__name__)
    return np.array(out)


def _translation_trial(
    robot: Robot,
    task: Task,
    model: TranslationJacobian,
    Q: np.ndarray,
    Q_held: np.ndarray,
    seed: int,
    noise: np.ndarray,
) -> float:
    from adaptkin.arms.setup import perturbed_robot
    from adaptkin.calibration.identifiability import chain_parameter_names
    from adaptkin.model.parameters import ParameterSet

    selection = ParameterSet(robot, chain_parameter_names(robot, task.frame))
    true_robot, _ = perturbed_robot(robot, selection, PERTURB[0], seed)
    frame, rows = true_robot.frame_id(task.frame), model.rows
    reg = model.regressor

    def true_points(Qs: np.ndarray) -> np.ndarray:
        return np.array([true_robot.frame_position(q, frame)[rows] for q in Qs])

    kin = [reg.evaluate(q) for q in Q]
    A = np.concatenate([k.Y[rows] for k in kin])
    y = (true_points(Q) + noise).ravel()
    y -= np.concatenate([k.x_nominal[rows] for k in kin])
    delta = np.linalg.lstsq(A, y, rcond=None)[0]
    held = [reg.evaluate(q) for q in Q_held]
    predicted = np.array([k.x_nominal[rows] + k.Y[rows] @ delta for k in held])
    return float(np.sqrt(np.mean(np.sum((predicted - true_points(Q_held)) ** 2, axis=1))))


def _geometric_trial(
    model: GeometricJacobian,
    Q: np.ndarray,
    Q_held: np.ndarray,
    seed: int,
    noise: np.ndarray,
) -> float:
    from adaptkin.arms.geometric_setup import perturbation
    from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
    from adaptkin.calibration.geometric_validation import held_out_rms

    geometry = model.geometry
    theta_true = perturbation(geometry, *PERTURB, seed)
    x, _, _ = predict(geometry, theta_true, Q)
    x = x + noise
    fit = fit_geometry(geometry, Q, x, settings=FitSettings(outlier_threshold=None))
    return held_out_rms(geometry, fit.theta, theta_true, Q_held)


def paired_difference(e: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """Mean and standard error [mm] of the per-seed difference ``e - reference`` [m] (paired
    seeds; the standard error is NaN with fewer than two)."""
    d = (np.asarray(e) - np.asarray(reference)) * 1e3
    se = float(np.std(d, ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")
    return {"paired_mm": float(np.mean(d)), "paired_se_mm": se}
