"""What ``report.html`` shows for the full geometric model, as data
(:class:`adaptkin.calibration.report_data.CalibrationReport`).

:func:`geometric_identification_report` fills it from a
:class:`adaptkin.calibration.geometric_identification.GeometricIdentification`
(``adaptkin identify --model offsets|full``); the simulated counterpart is
:func:`adaptkin.arms.geometric_simulation_report.geometric_simulation_report`. Both share:

- residuals (:func:`position_residuals`): ``|x_k - x(q_k; theta)|`` [m] per measured sample, in
  the measurement frame, for the nominal model (``theta = 0``) and the calibrated one;
- combinations (:func:`geometric_combinations`): every parameter as a change from the nominal
  URDF (nominal 0) [m or rad], the identified ones with their standard deviation and the
  dependent parameters that move with them, the dependent ones held (with the identified
  combination they move with), those held at the prior mean under priors;
- identifiability: the identification's summary lines (identified count, condition number,
  priors, cross-validated comparison, other branches moved) and, per dependent parameter, which
  data would make it identifiable.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identifiability import combination_text
from adaptkin.calibration.geometric_identification import GeometricIdentification, log_arrays
from adaptkin.calibration.joint_ranges import joint_ranges
from adaptkin.calibration.report_data import CalibrationReport, Combination
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot

__all__ = [
    "combination_text",
    "geometric_combinations",
    "geometric_identification_report",
    "position_residuals",
]


def position_residuals(
    geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """``|x_k - x(q_k; theta)|`` (K,) [m] on configurations ``q`` (K, nq), points ``x`` (K, 3)."""
    x_model, _, _ = predict(geometry, np.asarray(theta, dtype=float), q)
    return np.asarray(np.linalg.norm(np.asarray(x) - x_model, axis=1))


def geometric_combinations(
    geometry: GeometricModel,
    theta: np.ndarray,
    identified: list[int],
    combinations: dict[int, dict[int, float]],
    std: np.ndarray | None = None,
    weak: dict[int, float] | None = None,
    truth: np.ndarray | None = None,
) -> list[Combination]:
    """One :class:`Combination` per parameter (module docstring), identified ones first (in
    vector order), then the dependent ones; ``truth`` gives each identified parameter's error
    (meaningful when no dependent parameter moves with it: the others carry combinations)."""
    names, weak = geometry.names, weak or {}
    partners: dict[int, list[str]] = {k: [] for k in identified}
    for dependent, combo in combinations.items():
        for k in combo:
            partners.setdefault(k, []).append(names[dependent])
    out = []
    for k in sorted(identified):
        spread = float("nan") if std is None or k in weak else float(std[k])
        if k in weak:
            status = f"held at the prior mean (data std {weak[k]:.2g} x its prior sigma)"
        elif partners[k]:
            shown = ", ".join(partners[k][:3]) + (" ..." if len(partners[k]) > 3 else "")
            status = f"combination (with {shown})"
        else:
            status = "alone"
        error = float("nan")
        if truth is not None and not partners[k]:
            error = float(theta[k] - truth[k])
        out.append(Combination(
            names[k], 0.0, float(theta[k]), spread, status, error, geometry.parameters[k].unit,
        ))  # fmt: skip
    for k in sorted(set(range(geometry.size)) - set(identified)):
        status = f"dependent, held: moves with {combination_text(names, combinations.get(k, {}))}"
        out.append(Combination(names[k], 0.0, float(theta[k]), float("nan"), status,
                               unit=geometry.parameters[k].unit))  # fmt: skip
    return out


def _rms_max(values: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(values**2))), float(np.max(values))


def geometric_identification_report(
    ident: GeometricIdentification,
    robot: Robot,
    log: MeasurementLog,
    held_out_log: MeasurementLog | None = None,
    title: str = "adaptkin identify",
) -> CalibrationReport:
    """The report of :func:`adaptkin.calibration.geometric_identification.identify_geometry`.

    Args:
        ident: The identification.
        robot: The nominal robot.
        log: The training log (residuals, learned joint ranges).
        held_out_log: A held-out log: the nominal and calibrated models' position error on it,
            and its joint ranges.
        title: Page title.
    """
    geometry, fit = ident.geometry, ident.fit
    zero = np.zeros(geometry.size)
    q, x, R = log_arrays(robot, log)
    lines = ident.lines()
    lines += [
        f"{geometry.names[k]}: moves with {combination_text(geometry.names, combo)}"
        + (f"; {ident.hints[geometry.names[k]]}" if geometry.names[k] in ident.hints else "")
        for k, combo in fit.combinations.items()
    ]
    held_out: dict[str, tuple[float, float]] = {}
    held_ranges: dict[str, tuple[float, float]] = {}
    if held_out_log is not None:
        q_h, x_h, _ = log_arrays(robot, held_out_log)
        held_out = {
            "nominal": _rms_max(position_residuals(geometry, zero, q_h, x_h)),
            "calibrated": _rms_max(position_residuals(geometry, fit.theta, q_h, x_h)),
        }
        held_ranges = joint_ranges(held_out_log.joints, held_out_log.q)
    measured = "x,y,z" + (",rx,ry,rz" if R is not None else "")
    choice = "none" if ident.prior_scale is None else f"{ident.prior_scale} x default sigmas"
    return CalibrationReport(
        title=title,
        task=f"frame {geometry.frame}, measured {measured}, {geometry.size} parameters of the "
        f"full geometric model, {ident.observations} observations",
        time=log.t[log.measured],
        residual_before=position_residuals(geometry, zero, q, x),
        residual_after=position_residuals(geometry, fit.theta, q, x),
        combinations=geometric_combinations(
            geometry, fit.theta, fit.identified, fit.combinations, fit.std, fit.weak
        ),
        identifiability=lines,
        held_out=held_out,
        held_out_note="" if held_out_log is None else f"held-out log {held_out_log.path}",
        learned_ranges=joint_ranges(log.joints, log.q),
        held_out_ranges=held_ranges,
        notes=["Parameters are changes from the nominal URDF (nominal 0): translations [m], "
               "rotations and revolute joint offsets [rad]."],
        model_comparison=dict(ident.comparison),
        prior_comparison=dict(ident.cv_by_scale),
        prior_choice=f"priors of the final fit: {choice} (the lowest cross-validated RMS)"
        if ident.cv_by_scale else f"priors of the final fit: {choice}",
    )  # fmt: skip
