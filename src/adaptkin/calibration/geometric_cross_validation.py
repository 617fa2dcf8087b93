r"""Cross-validation of the full model's batch fit: the folds, the pooled held-out RMS, and the
prior scales it chooses among (:mod:`adaptkin.calibration.geometric_identification`, step 2;
:mod:`adaptkin.calibration.session_identification`).

``cross_validated_rms`` fits the model on every fold's complement
(:func:`adaptkin.calibration.geometric_fit.fit_geometry`, statistics off) and pools the squared
position errors [m^2] of each fold's observations at that fit: the RMS of the norm of the
position error over all held-out observations [m]; :func:`cross_validation` also counts the
fold fits that stopped at ``FitSettings.max_iterations`` still moving. :func:`choose_prior_scale`
takes the scale of lowest RMS among those whose fold fits all converged: a fold fit that stopped
short is not the estimate of its scale (its figure depends on where the iteration stopped, and
the final fit at that scale would stop short too), so such a scale is chosen only when no scale
converged. Folds are contiguous stretches of a motion
log (:func:`fold_kind`: successive samples nearly the same configuration), every ``folds``-th
observation for static postures, or index sets given by the caller (sessions: each fold holds
part of every session). The priors of a scale are ``sigma_kind = scale * PRIOR_SIGMAS[kind]``
(:func:`prior_sigmas`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.geometric_fit import PRIOR_SIGMAS, FitSettings, fit_geometry, predict
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "MOTION_STEP_RATIO",
    "PRIOR_SCALES",
    "ALIKE",
    "MARGINAL",
    "CrossValidation",
    "choose_prior_scale",
    "cross_validated_rms",
    "cross_validation",
    "fold_kind",
    "folds_of",
    "prior_sigmas",
    "separation",
]

#: Prior scales tried by default (None: no prior), in units of :data:`PRIOR_SIGMAS`.
PRIOR_SCALES: tuple[float | None, ...] = (None, 10.0, 3.0, 1.0, 0.3)

#: Fewer standard errors than this between the chosen prior scale's cross-validated mean
#: squared error and the next scale's make the choice marginal (:func:`choose_prior_scale`).
MARGINAL = 2.0

#: Cross-validated RMS within this fraction of each other predict alike: a choice between them
#: is not worth a warning.
ALIKE = 0.01

#: A log whose successive samples are closer in joint space (median step) than this fraction
#: of the samples' spread (RMS distance from their mean) is a motion: a time series.
MOTION_STEP_RATIO = 0.1


def fold_kind(q: np.ndarray) -> str:
    """How to cross-validate the observations ``q`` (K, nq), in log order: ``"blocked"`` (the
    folds are contiguous stretches of the log) for a motion (:data:`MOTION_STEP_RATIO`), whose
    neighbouring samples are nearly the same configuration, so that interleaved folds would
    score interpolation between them rather than the calibration's use elsewhere; otherwise
    ``"interleaved"`` (every ``folds``-th observation), for independent static postures."""
    if len(q) < 3:
        return "interleaved"
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    spread = float(np.sqrt(np.mean(np.sum((q - q.mean(axis=0)) ** 2, axis=1))))
    motion = spread > 0 and float(np.median(steps)) < MOTION_STEP_RATIO * spread
    return "blocked" if motion else "interleaved"


def folds_of(K: int, folds: int, kind: str = "interleaved") -> list[np.ndarray]:
    """The held-out index sets of ``folds`` folds of ``K`` observations, of ``kind``."""
    order = np.arange(K)
    if kind == "blocked":
        return list(np.array_split(order, folds))
    return [order[k::folds] for k in range(folds)]


@dataclass(frozen=True)
class CrossValidation:
    """The cross-validation of one model and prior scale.

    Attributes:
        rms: Pooled held-out position RMS [m].
        stopped: Fold fits that stopped at ``FitSettings.max_iterations`` still moving.
        fits: Fold fits.
        squares: Per fold, the held-out observations' squared position errors [m^2] (empty when
            the score is not a cross-validation).
        kind: The folds' kind (:func:`fold_kind`): which units :func:`separation` pairs.
        held: Per fold, the held-out observations' rows (``squares``' order; empty when the
            score is not a cross-validation).
    """

    rms: float
    stopped: int
    fits: int
    squares: tuple[np.ndarray, ...] = ()
    kind: str = "interleaved"
    held: tuple[np.ndarray, ...] = ()


def separation(best: CrossValidation, other: CrossValidation) -> float:
    """How many standard errors ``other``'s held-out mean squared error is above ``best``'s,
    paired on the same folds: per observation for interleaved folds (independent postures),
    per fold for blocked ones (a motion's neighbouring samples are not independent); ``inf``
    when there are fewer than 3 units to pair, or the two predict alike."""
    if not best.squares or len(best.squares) != len(other.squares):
        return float("inf")
    if best.kind == "blocked":
        d = np.array([np.mean(o) - np.mean(b) for b, o in zip(best.squares, other.squares,
                                                               strict=True)])  # fmt: skip
    else:
        d = np.concatenate(other.squares) - np.concatenate(best.squares)
    if d.size < 3:
        return float("inf")
    se = float(np.std(d, ddof=1)) / np.sqrt(d.size)
    mean = float(np.mean(d))
    if se <= 1e-12 * max(float(np.mean(np.concatenate(best.squares))), 1e-300):
        return float("inf") if mean >= 0 else 0.0
    return mean / se


def cross_validation(
    geometry: GeometricModel,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None,
    settings: FitSettings,
    folds: int = 5,
    kind: str = "interleaved",
    theta0: np.ndarray | None = None,
    held_out: Sequence[np.ndarray] | None = None,
) -> CrossValidation:
    """Position RMS [m] on each fold's observations of the fit on the others, pooled, and how
    many fold fits stopped short; folds of ``kind`` (:func:`fold_kind`), or the index sets
    ``held_out`` when given; every fit starts at ``theta0``
    (:func:`~adaptkin.calibration.geometric_fit.fit_geometry`'s)."""
    squares, stopped = [], 0
    sets = folds_of(len(q), folds, kind) if held_out is None else held_out
    for held in sets:
        train = np.setdiff1d(np.arange(len(q)), held)
        R_train = None if R is None else R[train]
        fit = fit_geometry(geometry, q[train], x[train], R_train, settings, theta0,
                           statistics=False)  # fmt: skip
        stopped += not fit.converged
        x_held, _, _ = predict(geometry, fit.theta, q[held])
        squares.append(np.sum((x_held - x[held]) ** 2, axis=1))
    rms = float(np.sqrt(np.mean(np.concatenate(squares))))
    return CrossValidation(rms, stopped, len(sets), tuple(squares), kind,
                           tuple(np.asarray(h) for h in sets))  # fmt: skip


def cross_validated_rms(
    geometry: GeometricModel,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None,
    settings: FitSettings,
    folds: int = 5,
    kind: str = "interleaved",
    theta0: np.ndarray | None = None,
    held_out: Sequence[np.ndarray] | None = None,
) -> float:
    """:func:`cross_validation`'s pooled RMS [m] alone."""
    return cross_validation(geometry, q, x, R, settings, folds, kind, theta0, held_out).rms


def choose_prior_scale(
    scores: dict[float | None, CrossValidation], by: str = "cross-validation"
) -> tuple[float | None, str | None]:
    """The scale of lowest RMS among those whose fits all converged (any scale when none did),
    and a note (None when there is nothing to say) naming the scales left out for stopping short
    when one of them had the lowest RMS, and saying when the chosen scale's cross-validation is
    within :data:`MARGINAL` standard errors of the next eligible scale's (:func:`separation`)
    while their RMS differ by more than :data:`ALIKE`: then a few postures more or less could
    change the choice, and it matters; ``by`` names the score."""
    converged = [s for s, v in scores.items() if v.stopped == 0] or list(scores)
    chosen = min(converged, key=lambda s: scores[s].rms)
    best = min(scores, key=lambda s: scores[s].rms)
    name = "none" if chosen is None else chosen
    notes = []
    if best != chosen:
        left = ", ".join(
            f"{'none' if s is None else s} ({v.stopped} of {v.fits} stopped, {v.rms * 1e3:.3g} mm)"
            for s, v in scores.items()
            if v.stopped and v.rms < scores[chosen].rms
        )
        notes.append(
            f"prior scale {name} chosen by {by} ({scores[chosen].rms * 1e3:.3g} mm); left out, "
            "although lower, because some of their fits stopped at the Gauss-Newton step limit "
            f"still moving: {left}"
        )
    others = [s for s in converged if s != chosen]
    if others:
        runner = min(others, key=lambda s: scores[s].rms)
        z = separation(scores[chosen], scores[runner])
        if z < MARGINAL and scores[runner].rms > (1.0 + ALIKE) * scores[chosen].rms:
            unit = "fold" if scores[chosen].kind == "blocked" else "observation"
            notes.append(
                f"the {by} hardly separates prior scale {name} "
                f"({scores[chosen].rms * 1e3:.3g} mm) from {'none' if runner is None else runner}"
                f" ({scores[runner].rms * 1e3:.3g} mm): {z:.2g} standard errors of the "
                f"per-{unit} differences, so a few postures more or less could change the "
                "choice; another session decides it better (identify --prior-log OTHER.csv), or "
                "state it (--prior-scale S|none)"
            )
    return chosen, "; ".join(notes) or None


def prior_sigmas(scale: float | None) -> dict[str, float] | None:
    """The Gaussian priors of a scale: ``scale * PRIOR_SIGMAS`` per kind (None: no prior)."""
    return None if scale is None else {k: scale * v for k, v in PRIOR_SIGMAS.items()}
