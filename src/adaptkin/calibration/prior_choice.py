"""The prior scale of a full-model calibration from one log (:mod:`adaptkin.calibration.
geometric_identification`, step 2): fixed, chosen by cross-validation over the log's
observations, or chosen on another session of the same arm.

Every scale ``s`` of ``prior_scales`` sets Gaussian priors ``sigma_kind = s * PRIOR_SIGMAS[kind]``
(None: no prior; :func:`~adaptkin.calibration.geometric_cross_validation.prior_sigmas`). With
one scale it is fixed. With ``prior_log`` the model is fitted to the whole log at every scale
and the scale of lowest position RMS [m] on that other session wins: cross-validation within
one session cannot see what changes from session to session. Otherwise ``folds``-fold
cross-validation over the (decimated) observations scores each scale
(:func:`~adaptkin.calibration.geometric_cross_validation.cross_validation`). Either way a scale
whose fits stopped at the Gauss-Newton step limit still moving is chosen only when none
converged (:func:`~adaptkin.calibration.geometric_cross_validation.choose_prior_scale`); the
note says what was left out, when the cross-validation hardly separates the chosen scale
from the next, and when the chosen scale's score rests on a few observations
(:func:`~adaptkin.calibration.cv_dominance.dominance_note`: postures alone in their region).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from adaptkin.calibration.cv_dominance import dominance_note
from adaptkin.calibration.geometric_cross_validation import (
    CrossValidation,
    choose_prior_scale,
    cross_validation,
    prior_sigmas,
)
from adaptkin.calibration.geometric_fit import FitSettings, GeometryFit, fit_geometry, predict
from adaptkin.model.geometric_model import GeometricModel

__all__ = ["PriorChoice", "choose_prior"]


@dataclass
class PriorChoice:
    """The chosen prior scale and how.

    Attributes:
        scale: The scale (None: no prior).
        how: ``"fixed"``, ``"cross-validation"`` or ``"chosen on the prior log"``.
        cv_by_scale: Cross-validated position RMS [m] per scale tried (by ``str(scale)``).
        on_log_by_scale: Position RMS [m] on the prior log per scale tried.
        fit: The fit on the whole log at the chosen scale, when the choice made it (prior log).
        note: What the warnings say of the choice: a scale left out for stopping short, a
            marginal cross-validation (None: nothing).
    """

    scale: float | None
    how: str
    cv_by_scale: dict[str, float] = field(default_factory=dict)
    on_log_by_scale: dict[str, float] = field(default_factory=dict)
    fit: GeometryFit | None = None
    note: str | None = None


def choose_prior(
    geometry: GeometricModel,
    data: tuple[np.ndarray, np.ndarray, np.ndarray | None],
    decimated: tuple[np.ndarray, np.ndarray, np.ndarray | None],
    settings: FitSettings,
    prior_scales: Sequence[float | None],
    folds: int,
    kind: str,
    prior_log: tuple[np.ndarray, np.ndarray] | None = None,
    theta0: np.ndarray | None = None,
    held_out: Sequence[np.ndarray] | None = None,
) -> PriorChoice:
    """The prior scale (module docstring) for the log ``data`` = ``(q, x, R)``, cross-validated
    on ``decimated`` (the same arrays, fewer observations) with folds of ``kind``, or the index
    sets ``held_out`` when given, every fold fit starting at ``theta0``
    (:func:`~adaptkin.calibration.geometric_cross_validation.cross_validation`); ``prior_log``
    ``(q, x)`` of another session chooses instead."""
    if len(prior_scales) == 1:
        return PriorChoice(prior_scales[0], "fixed")
    if prior_log is not None:
        qv, xv = prior_log
        fits, on_log = {}, {}
        for scale in prior_scales:
            fits[scale] = fit_geometry(geometry, *data, replace(settings,
                                       priors=prior_sigmas(scale)))  # fmt: skip
            x_model, _, _ = predict(geometry, fits[scale].theta, qv)
            on_log[str(scale)] = float(np.sqrt(np.mean(np.sum((x_model - xv) ** 2, axis=1))))
        scale, note = choose_prior_scale(
            {s: CrossValidation(on_log[str(s)], int(not fits[s].converged), 1)
             for s in prior_scales}, "the RMS on the prior log",
        )  # fmt: skip
        return PriorChoice(scale, "chosen on the prior log", {}, on_log, fits[scale], note)
    scores = {
        scale: cross_validation(geometry, *decimated, replace(settings,
                                priors=prior_sigmas(scale)), folds, kind, theta0, held_out)
        for scale in prior_scales
    }  # fmt: skip
    scale, note = choose_prior_scale(scores)
    resting = dominance_note(scores[scale], scale, decimated[0], chain_coordinates(geometry))
    note = "; ".join(n for n in (note, resting) if n) or None
    cv = {str(s): score.rms for s, score in scores.items()}
    return PriorChoice(scale, "cross-validation", cv, note=note)


def chain_coordinates(geometry: object) -> list[tuple[str, int, str]]:
    """``(name, index in q, unit)`` of the one-coordinate moving joints of the model's chain (a
    :class:`~adaptkin.calibration.geometric_sessions.SessionGeometry`'s arm model's)."""
    model = getattr(geometry, "geometry", geometry)
    assert isinstance(model, GeometricModel)
    joints = model.robot.model.joints
    return [(j.name, int(joints[j.joint_id].idx_q), "m" if j.kind == "prismatic" else "rad")
            for j in model.chain if j.moving and joints[j.joint_id].nq == 1]  # fmt: skip
