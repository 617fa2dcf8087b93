"""The one-session k-fold protocol of the UR10 hand-eye and TALOS contact sessions.

A session of static postures with no second session to judge on is split into folds by the rule
figaroh-examples' UR10 hand-eye protocol freezes (``hand_eye_protocol.yaml``, version 1):
``numpy.random.default_rng(seed).permutation(count)`` cut by ``numpy.array_split`` into ``k``
parts. Each model is fitted by :func:`adaptkin.calibration.geometric_identification.
identify_geometry` on the other folds' rows alone (no posture rejected by hand), judged on the
fold's rows with the training frames (base, marker) carried over, and the errors of every
posture, each held out once, are pooled: the RMS over postures of the position error norm [mm]
and, for a 6-D pose log, of the geodesic orientation error ``|log3(R_measured^T R_model)|``
[deg], never mixed into one number. This is weaker evidence than a held-out session: the
folds share the session's day, mounting and tracker registration.

Models (``model_arguments``):

=====================  ============================================================================
``registration``       nominal joints: ``base.*``, ``marker.*`` (and the rotations of
                       ``tool_joint``'s origin, which turn a 6-D sensor's axes from the frame's)
``translations``       + every origin translation on the chain (preset ``translations``)
``offsets``            + every origin translation and joint offset on the chain (preset ``offsets``)
``full``               the library's default full model with base and marker, priors chosen by
                       cross-validation on the training rows
``full+compliance``    the same with every revolute chain joint's gravity compliance
                       (``identify_geometry(compliance=True)``)
=====================  ============================================================================
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.calibration.geometric_validation import orientation_errors
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

MODELS = ("registration", "translations", "offsets", "full", "full+compliance")


def protocol_folds(count: int, k: int = 5, seed: int = 0) -> list[np.ndarray]:
    """The held-out rows of each fold: a seeded permutation cut into ``k`` parts (sorted)."""
    order = np.random.default_rng(seed).permutation(count)
    return [np.sort(part) for part in np.array_split(order, k)]


def fixed_prior_scales(text: str | None) -> tuple[float | None, ...] | None:
    """The drivers' ``--prior-scale`` option: None (the library's choice by cross-validation on
    each fold), ``"none"`` (no prior) or a number, as ``identify_geometry``'s ``prior_scales``."""
    if text is None:
        return None
    return (None,) if text == "none" else (float(text),)


def rows(log: MeasurementLog, index: np.ndarray) -> MeasurementLog:
    """The log restricted to the rows ``index``."""
    return MeasurementLog(log.t[index], log.joints, log.q[index], log.axes, log.x[index], log.path)


def model_arguments(robot: Robot, model: str, frame: str, tool_joint: str | None) -> dict:
    """``identify_geometry`` keywords of a model of the module docstring."""
    turn = [] if tool_joint is None else [f"{tool_joint}.r{a}" for a in "xyz"]
    if model == "registration":
        return {"params": ["base.*", "marker.*", *turn]}
    if model in ("translations", "offsets"):
        return {"params": [*preset_names(robot, frame, model, True, True), *turn]}
    if model == "full":
        return {"model": "full"}
    if model == "full+compliance":
        return {"model": "full", "compliance": True}
    raise ValueError(f"unknown model {model!r}; valid: {', '.join(MODELS)}")


def pose_errors(robot, geometry, theta, log: MeasurementLog) -> tuple[np.ndarray, np.ndarray]:
    """Position error norms [mm] and geodesic orientation errors [deg] of ``log``'s rows, the
    model ``geometry`` at ``theta`` (orientation errors empty for a position log)."""
    q, x, R = log_arrays(robot, log)
    x_model, R_model, _ = predict(geometry, theta, q)
    position = np.linalg.norm(x_model - x, axis=1) * 1e3
    if R is None:
        return position, np.zeros(0)
    return position, np.degrees(orientation_errors(R, R_model))


def least_determined(ident) -> tuple[str, float]:
    """The fitted translation parameter with the largest standard deviation [m]: the
    representative of the direction the training rows determine worst."""
    fit, parameters = ident.fit, ident.geometry.parameters
    translations = [k for k in fit.fitted if parameters[k].kind in ("translation", "base", "marker")
                    and parameters[k].axis < 3]  # fmt: skip
    k = max(translations, key=lambda j: fit.std[j])
    return ident.geometry.names[k], float(fit.std[k])


def write_json(path: Path | None, results: list) -> None:
    """The drivers' ``--json``: ``results`` written to ``path`` (its folder made), or nothing
    when ``path`` is None."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2))


def rms(values) -> float:
    """Root mean square of ``values`` (NaN when empty)."""
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def held_out(
    robot: Robot, log: MeasurementLog, model: str, weight: float | str | None, frame: str,
    tool_joint: str | None = None, prior_scales: tuple | None = None, k: int = 5, seed: int = 0,
) -> dict:  # fmt: skip
    """The model fitted on each fold's training rows, judged on its held-out rows, pooled;
    ``prior_scales`` None: the library's choice by cross-validation; ``weight``: the
    orientation rows' weight [m/rad] or ``"auto"`` (ignored for a position log)."""
    position, orientation, folds = [], [], []
    start = time.perf_counter()
    for held in protocol_folds(len(log), k, seed):
        train = np.setdiff1d(np.arange(len(log)), held)
        options = model_arguments(robot, model, frame, tool_joint)
        if prior_scales is not None:
            options["prior_scales"] = prior_scales
        ident = identify_geometry(robot, frame, rows(log, train), compare=False,
                                  orientation_weight=weight, **options)  # fmt: skip
        p, o = pose_errors(robot, ident.geometry, ident.fit.theta, rows(log, held))
        position += list(p)
        orientation += list(o)
        folds.append({
            "held_out_rows": held.tolist(), "identified": len(ident.fit.identified),
            "fitted": len(ident.fit.fitted), "prior_scale": ident.prior_scale,
            "orientation_weight": ident.orientation_weight,
            "train_position_rms_mm": ident.fit.rms * 1e3,
            "weight_warning": any("orientation rows weighted" in w for w in ident.warnings),
            "condition": ident.fit.condition, "iterations": ident.fit.iterations,
            "converged": ident.fit.converged,
            "least_determined": least_determined(ident),
        })  # fmt: skip
    p, o = np.array(position), np.array(orientation)
    return {
        "model": model, "weight": weight, "position_rms_mm": rms(p),
        "position_max_mm": float(p.max()), "orientation_rms_deg": rms(o),
        "orientation_max_deg": float(o.max()) if o.size else float("nan"), "folds": folds,
        "seconds": time.perf_counter() - start,
    }  # fmt: skip
