r"""Checks that a calibration from a log learned something worth writing.

:func:`adaptkin.calibration.log_identification.identify_from_log` refuses or warns, rather than
writing a calibration silently:

* **Too few samples** (:func:`check_sample_count`, an error): the absolute fit determines ``r``
  combinations from ``K`` measured samples of ``m_p`` position axes; with fewer than
  :data:`MIN_ROWS_PER_COMBINATION` ``* r`` rows (``K m_p``) the residual has too few degrees of
  freedom to estimate the noise, to reject outliers or to check the fit (3 samples of a UR5 fit
  6 combinations exactly, with a residual that says nothing).
* **A residual far above the noise** (:func:`result_warnings`, a warning): the residual standard
  deviation per axis ``sigma`` [m] of the absolute fit, the larger of the robust fit's (kept
  samples) and the RMS over every measured sample, is compared with

  - :data:`RESIDUAL_LIMIT` (5 mm): a tracker is 0.01-1 mm class; more is a model that cannot
    describe the data;
  - :data:`NOISE_RATIO` (10) times the noise measured on the log itself, when ``sigma`` is above
    :data:`RESIDUAL_FLOOR` (1 mm): the noise estimate is ``1.4826 MAD(d2) / sqrt(6)`` of the
    second differences ``d2_k = x_{k+1} - 2 x_k + x_{k-1}`` of successive measured samples (white
    noise of std ``s`` gives ``std(d2) = sqrt(6) s``; the motion's curvature only raises it, so
    the estimate errs towards fewer warnings).

  The usual causes: a joint that moves but is not in ``--joints`` (named when the log has its
  column); measurements in a tracker's frame of their own (said when a rigid transform of the
  nominal model's positions onto the measurements leaves less than a fifth of the residual:
  then ``--base`` is what is missing); the wrong frame, axes or nominal URDF.
* **Many samples rejected** (a warning): more than :data:`REJECTED_FRACTION` of the samples
  rejected by the robust rule means the model, not the tracker, is wrong.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from adaptkin.calibration.batch import MAD_TO_STD, SubspaceFit
from adaptkin.calibration.frames_file import Frames, file_sha256
from adaptkin.calibration.geometric_directions import tool_rotations
from adaptkin.exceptions import NotIdentifiable
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

if TYPE_CHECKING:
    from adaptkin.calibration.geometric_fit import GeometryFit
    from adaptkin.model.geometry_parameters import ParameterVector

__all__ = [
    "MIN_ROWS_PER_COMBINATION",
    "NOISE_RATIO",
    "REJECTED_FRACTION",
    "RESIDUAL_FLOOR",
    "RESIDUAL_LIMIT",
    "TOOL_TURN",
    "check_sample_count",
    "geometric_result_warnings",
    "measurement_noise",
    "nominal_positions",
    "result_warnings",
    "tool_frame_note",
    "turns_the_frame",
]

#: Measured position rows needed per identified combination.
MIN_ROWS_PER_COMBINATION = 5
#: Residual std [m] above which a calibration is flagged whatever the noise.
RESIDUAL_LIMIT = 5e-3
#: Residual std over the log's own noise estimate above which a calibration is flagged...
NOISE_RATIO = 10.0
#: ... when the residual std [m] is also above this.
RESIDUAL_FLOOR = 1e-3
#: Fraction of samples rejected by the robust rule above which a calibration is flagged.
REJECTED_FRACTION = 0.2
#: A logged joint whose range [rad or m] exceeds this counts as moving.
MOVING_RANGE = 1e-3


def check_sample_count(samples: int, rows_per_sample: int, combinations: int) -> None:
    """Refuse a fit of ``combinations`` from ``samples`` measured samples of ``rows_per_sample``
    position axes when ``samples * rows_per_sample < MIN_ROWS_PER_COMBINATION * combinations``.

    Raises:
        NotIdentifiable: Too few samples; says how many are needed.
    """
    needed = MIN_ROWS_PER_COMBINATION * combinations
    if samples * rows_per_sample < needed:
        at_least = -(-needed // max(rows_per_sample, 1))
        raise NotIdentifiable(
            f"{samples} measured samples ({samples * rows_per_sample} position values) are too "
            f"few to identify {combinations} combinations: at least {at_least} samples are "
            f"needed ({MIN_ROWS_PER_COMBINATION} values per combination)",
            hint="record a longer log, or select fewer parameters",
        )


def measurement_noise(x: np.ndarray) -> float:
    """Noise std per axis [m] estimated from the second differences of successive measured
    samples ``x`` (K, m) (module docstring); NaN with fewer than 3 samples."""
    x = np.asarray(x, dtype=float)
    x = x[np.all(np.isfinite(x), axis=1)]
    if len(x) < 3:
        return float("nan")
    d2 = (x[2:] - 2 * x[1:-1] + x[:-2]).ravel()
    return float(MAD_TO_STD * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def result_warnings(
    fit: SubspaceFit,
    residuals: np.ndarray,
    log: MeasurementLog,
    task: Task,
    nominal: Callable[[np.ndarray], np.ndarray] | None = None,
) -> list[str]:
    """Warnings about the absolute fit of ``log`` (module docstring); empty when it looks sane.

    Args:
        fit: The absolute fit.
        residuals: Its residuals on every measured sample and position axis [m].
        log: The log fitted.
        task: Its task (frame, axes, joints).
        nominal: The nominal model's positions (n, 3) [m] of the frame at the log's samples of
            the given indices (n,), for the tracker-frame check (called only when the residual
            is high; skipped without it).
    """
    warnings = []
    x = log.x[:, [log.axes.index(a) for a in task.axes]][:, task.position_rows]
    noise = measurement_noise(x)
    spread = float(np.sqrt(np.mean(np.square(residuals)))) if residuals.size else 0.0
    sigma = max(fit.sigma, spread)
    high = sigma > RESIDUAL_LIMIT or (
        sigma > RESIDUAL_FLOOR and np.isfinite(noise) and sigma > NOISE_RATIO * noise
    )
    if high:
        unlisted = [
            j
            for k, j in enumerate(log.joints)
            if j not in task.joints and np.ptp(log.q[:, k]) > MOVING_RANGE
        ]
        framed = None if unlisted or nominal is None else _registered_rms(nominal, x)
        if unlisted:
            cause = f"logged joints not in --joints move: {', '.join(unlisted)}"
        elif framed is not None and framed < 0.2 * sigma:
            cause = (
                "the measurements are in a frame of their own (a tracker's): a rigid transform "
                f"of the nominal model's positions onto them leaves {framed * 1e3:.3g} mm RMS "
                "per axis; "
                "fit the URDF root's pose in the tracker frame too (--base; --marker for the "
                "marker's offset on the tool)"
            )
        else:
            cause = (
                "a joint that moved is missing from the log or from --joints, or the frame, "
                "axes or nominal URDF are not those of the measurements"
            )
        warnings.append(
            f"the residual of the calibration is {fit.sigma * 1e3:.3g} mm std on the samples "
            f"kept, {spread * 1e3:.3g} mm RMS on all, far above the "
            f"measurement noise ({noise * 1e3:.3g} mm estimated on the log; limit "
            f"{RESIDUAL_LIMIT * 1e3:g} mm, or {NOISE_RATIO:g}x the noise above "
            f"{RESIDUAL_FLOOR * 1e3:g} mm): the model does not describe the data. Likely: {cause}"
        )
    rejected = int((~fit.keep).sum())
    if fit.keep.size and rejected > REJECTED_FRACTION * fit.keep.size:
        warnings.append(
            f"the robust fit rejected {rejected} of {fit.keep.size} samples "
            f"(> {REJECTED_FRACTION:.0%}): the model, not the tracker, is probably wrong"
        )
    return warnings


#: Most samples of the tracker-frame check.
REGISTRATION_SAMPLES = 2000


def _registered_rms(nominal: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> float | None:
    """RMS per axis [m] left when the nominal positions of (at most
    :data:`REGISTRATION_SAMPLES` evenly spaced) measured samples of ``x`` (K, 3) are mapped onto
    their measurements by the best rigid transform (Kabsch); None unless the log measures all
    three position axes at four samples or more."""
    from adaptkin.calibration.geometric_registration import registration

    index = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    if x.shape[1] != 3 or len(index) < 4:
        return None
    index = index[:: max(1, -(-len(index) // REGISTRATION_SAMPLES))]
    a, b = nominal(index), x[index]
    pose = registration(a, b)
    return float(np.sqrt(np.mean((a @ pose.rotation.T + pose.translation - b) ** 2)))


def geometric_result_warnings(
    sigma: float, residuals: np.ndarray, keep: np.ndarray, x: np.ndarray, identified: int,
    unturned: bool = False,
) -> list[str]:  # fmt: skip
    """The same checks for the full model's fit (:func:`adaptkin.calibration.
    geometric_identification.identify_geometry`), whose every logged joint is in the model:

    * the residual far above the noise (as :func:`result_warnings`; the cause named is a joint
      that moved but is not in the log, or the frame, marker or nominal URDF);
    * more than :data:`REJECTED_FRACTION` of the observations rejected;
    * fewer than 3 position values per identified combination: the residual, the noise and
      the standard deviations rest on few degrees of freedom (with none, the fit is refused,
      :class:`NotIdentifiable`).

    Args:
        sigma: Residual std per row of the kept observations [m].
        residuals: Position residuals (K, 3) of every observation [m].
        keep: Observations kept by the robust rule (K,).
        x: The measured positions (K, 3) in log order [m].
        identified: Identified combinations.
        unturned: Orientations were logged but no selected parameter turns the task frame
            after the last moving joint (its origin rotation or a fixed joint's below it): a
            tracked body whose axes are turned from the frame's cannot be fitted, and the
            residual warning names it.

    Raises:
        NotIdentifiable: No more position values than identified combinations.
    """
    rows = residuals.size
    if rows <= identified:
        raise NotIdentifiable(
            f"{rows} position values cannot check a fit of {identified} combinations (the fit "
            "is exact whatever the data)",
            hint="record more postures or a longer motion, or select fewer parameters",
        )
    warnings = []
    noise = measurement_noise(x)
    spread = float(np.sqrt(np.mean(np.square(residuals)))) if rows else 0.0
    worst = max(sigma, spread)
    if worst > RESIDUAL_LIMIT or (
        worst > RESIDUAL_FLOOR and np.isfinite(noise) and worst > NOISE_RATIO * noise
    ):
        warnings.append(
            f"the residual of the calibration is {sigma * 1e3:.3g} mm std on the observations "
            f"kept, {spread * 1e3:.3g} mm RMS on all, far above the measurement noise "
            f"({noise * 1e3:.3g} mm estimated on the log): the model does not describe the "
            "data. Likely: a joint that moved is not in the log, or the frame, the marker or "
            "the nominal URDF are not those of the measurements"
            + (
                "; or the tracked body's axes are turned from the frame's, which no selected "
                "parameter can turn (--model full, or the rotations of the last joint's origin "
                "or of the fixed joints below it in --params)"
                if unturned
                else ""
            )
        )
    rejected = int((~keep).sum())
    if keep.size and rejected > REJECTED_FRACTION * keep.size:
        warnings.append(
            f"the robust fit rejected {rejected} of {keep.size} observations "
            f"(> {REJECTED_FRACTION:.0%}): the model, not the tracker, is probably wrong"
        )
    if rows < 3 * identified:
        warnings.append(
            f"{rows} position values for {identified} identified combinations (fewer than 3 "
            "each): the residual, the noise and the standard deviations rest on few degrees of "
            "freedom; record more postures or select fewer parameters"
        )
    return warnings


def turns_the_frame(geometry: GeometricModel) -> bool:
    """Whether a selected parameter turns the task frame after the last moving joint (that
    joint's origin rotation, or a fixed joint's below it): what a tracked body whose axes are
    turned from the frame's needs (``unturned`` of :func:`geometric_result_warnings`)."""
    last = max((k for k, j in enumerate(geometry.chain) if j.moving), default=0)
    tail = {j.name for j in geometry.chain[last:]}
    return any(p.kind == "rotation" and p.owner in tail for p in geometry.parameters)


def nominal_positions(
    robot: Robot, task: Task, q_full: np.ndarray
) -> Callable[[np.ndarray], np.ndarray] | None:
    """The nominal positions [m] of the task's frame at the log samples of given indices, for
    :func:`result_warnings`; None unless the task measures x, y and z."""
    if len(task.position_rows) != 3:
        return None
    return lambda index: np.array([robot.frame_position(q, task.frame_id) for q in q_full[index]])


def unconverged_warning(
    fit: GeometryFit, geometry: ParameterVector, max_iterations: int
) -> str | None:
    """A warning when the full model's fit stopped at ``max_iterations`` steps, still moving
    (``fit.converged`` False, :class:`~adaptkin.calibration.geometric_fit.GeometryFit`), naming
    its three least determined fitted parameters (largest standard deviation in their unit):
    directions the data determine weakly, which wander along a flat valley of the cost, so the
    estimate depends on where the iteration stopped. None when it converged."""
    if fit.converged:
        return None
    joints = [k for k in fit.fitted if geometry.parameters[k].kind not in ("base", "marker")]
    weakest = sorted(joints or fit.fitted, key=lambda k: -fit.std[k])[:3]
    units = geometry.units()
    named = ", ".join(
        f"{geometry.names[k]} = {fit.theta[k]:.3g} +- {fit.std[k]:.2g} {units[k]}" for k in weakest
    )
    return (
        f"the fit stopped at {max_iterations} Gauss-Newton steps (FitSettings.max_iterations) "
        f"still moving: directions the data determine weakly wander along a flat valley of the "
        f"cost, and the estimate depends on where it stopped (least determined: {named}); "
        "priors hold them (identify --prior-scale S, or the cross-validated choice), and "
        "postures spread over every joint's range determine them"
    )


def compliance_note(fit: GeometryFit, geometry: ParameterVector) -> str | None:
    """What to know of the fitted gravity compliances (``<joint>.compliance`` [rad/Nm],
    :mod:`adaptkin.model.geometry_parameters`), None when none was fitted: each value with its
    stiffness ``k = -1/c`` [Nm/rad]; that ``calibrated.urdf`` does not carry them (not URDF
    quantities: ``frames.json`` does); and which are positive, a joint turning
    *against* its gravity load, which a joint's own elasticity does not do (the compliance
    then carries another effect that varies with the load)."""
    fitted = [k for k in fit.fitted if geometry.parameters[k].kind == "compliance"]
    if not fitted:
        return None
    values = ", ".join(
        f"{geometry.names[k]} = {fit.theta[k] * 1e3:.3g} +- {fit.std[k] * 1e3:.2g} mrad/Nm"
        + (f" (k = {-1 / fit.theta[k]:.3g} Nm/rad)" if fit.theta[k] < 0 else "")
        for k in fitted
    )
    against = [geometry.names[k] for k in fitted if fit.theta[k] > 0]
    return (
        f"gravity compliances fitted: {values}; calibrated.urdf does not carry them "
        "(frames.json does, for the gravity torques of the URDF calibrated from), so a "
        "prediction from the URDF alone is off by their deflection"
        + (f"; positive (turning against the load, not elasticity): {', '.join(against)}"
           if against else "")
    )  # fmt: skip


#: A fitted turn of the tool's fixed joints [rad] above which it is a mounting, not an error
#: of the URDF: machining errors of an origin are milliradians, a tracked body's mounting any
#: angle (0.5 rad for the UR10 camera of docs/real-data.md, section 12).
TOOL_TURN = 0.02


def tool_frame_note(fit: GeometryFit, geometry: GeometricModel) -> str | None:
    """A note when a pose fit turned one of the tool's fixed joints by more than
    :data:`TOOL_TURN` (their origin rotations carry the tracked body's axes,
    :func:`~adaptkin.calibration.geometric_directions.tool_rotations`; fitted, or held at the
    registered start): ``calibrated.urdf`` then writes that turn into the joint's origin, so
    its task frame is the tracked body's, and no longer the nominal frame a controller's tool
    or TCP may be defined on. None otherwise."""
    turns: dict[str, np.ndarray] = {}
    for k in tool_rotations(geometry):  # fitted, or held at the registered start
        p = geometry.parameters[k]
        turns.setdefault(p.owner, np.zeros(3))[p.axis - 3] = fit.theta[k]
    angles = {joint: float(np.linalg.norm(w)) for joint, w in turns.items()}
    large = {joint: angle for joint, angle in angles.items() if angle > TOOL_TURN}
    if not large:
        return None
    named = ", ".join(f"{joint!r} by {angle:.3g} rad" for joint, angle in large.items())
    return (
        f"the tracked body's axes are turned from those of frame {geometry.frame!r}: the fit "
        f"turned the origin of {named} (more than {TOOL_TURN} rad: a mounting, not a URDF "
        f"error), which calibrated.urdf writes, so its {geometry.frame!r} is the tracked "
        "body's frame; if that frame is also a tool or TCP frame of your controller, add a "
        "fixed frame for the tracked body below it in the URDF and calibrate on that frame "
        "(--frame): the joint nearest the task frame carries the mounting, the others keep "
        "their origins"
    )


def torques_note(frames: Frames | None, torques_urdf: str | Path | None) -> str | None:
    """A warning when ``frames`` (a ``frames.json``) holds compliances whose gravity torques
    come from another URDF than ``torques_urdf``, the one a model takes them from (by sha256):
    typically re-registering or checking from a calibrated URDF alone, whose torques differ
    from the nominal URDF's by the identified geometry's change, so the deflections are off to
    second order. None otherwise."""
    if frames is None or not frames.compliance:
        return None
    if torques_urdf is not None and file_sha256(torques_urdf) == frames.torques_urdf_sha256:
        return None
    name = None if torques_urdf is None else Path(torques_urdf).name
    return (
        f"frames.json's compliances refer to the gravity torques of {frames.torques_urdf} "
        f"(sha256 {frames.torques_urdf_sha256}), not of {name}: the deflections are off by "
        "the torques' change with the calibrated geometry (second order); give the URDF they "
        "were calibrated from (--torques-urdf; torques=... in Python)"
    )
