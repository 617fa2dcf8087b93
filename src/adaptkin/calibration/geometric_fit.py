r"""Batch calibration of the full geometric model: base parameters, Gauss-Newton with a trust
region (Levenberg-Marquardt), robust rejection, Gaussian priors.

Data: ``K`` observations ``(q_k, x_k)`` (static postures or samples of a motion), with the
orientation ``R_k`` for pose measurements. Residuals, stacked per observation,

.. math::  r_k(\theta) = \big(x_k - x(q_k; \theta),\; w_R \log_3(R_k R(q_k; \theta)^T)\big),

``w_R`` [m/rad] the stated weight of orientation rows (:class:`FitSettings`), and prior rows
``(theta_j - theta_{0,j}) / sigma_kind`` for the kinds given a prior (MAP estimation), scaled by
the residual standard deviation so that ``sigma_kind`` reads in parameter units.

1. **Registration** (when base rotations are selected): the base pose starts from the rigid
   transform that best maps the nominal model's predictions onto the measurements (Kabsch), so
   that Gauss-Newton starts in its basin even when the tracker is metres away and turned; then
   the base and the marker are fitted together at the nominal joints (Gauss-Newton on those
   parameters alone), so that the next step sees the marker where it is. On a pose log the
   measured body's axes are a frame too (the rotations of the tool's fixed joints,
   :func:`~adaptkin.calibration.geometric_directions.tool_rotations`): they start at the
   rotation that best maps the predicted orientations onto the measured ones
   (:func:`~adaptkin.calibration.geometric_registration.registered_tool`), join that fit, and
   have no prior.
2. **Base parameters** at that start: QR with column pivoting of the stacked Jacobian (columns
   scaled to unit norm; exact duplicates resolved by
   :func:`~adaptkin.calibration.geometric_directions.preference`; on a tree, the measured
   branch's own columns first, :func:`~adaptkin.calibration.geometric_directions.branch_keys`,
   so that parameters shared with other branches stay dependent, held at their start, when
   local ones carry their direction; the origin rotations and offsets of joints that do not
   move in the data after every other column,
   :func:`~adaptkin.calibration.geometric_directions.pivot_keys`); columns whose pivot falls
   below ``rcond`` times the largest are not identifiable from these data on their own, and
   each is reported with the identified columns it moves with (:attr:`GeometryFit.
   combinations`). At a solution far from the start the numerical rank can grow, and the
   analysis is redone there (after step 5): a direction can be invisible at the start and real
   at the solution (the offset of a last joint whose axis passes through the nominal tool
   point, once the fitted tool origins put the point 7 mm off that axis), or separated only by
   second-order effects (an origin rotation about a joint's axis and the joint's offset, once
   the origin has other rotations), whose fit drifts to absurd values without lowering the
   residual. The larger set keeps the identified columns (pivoted first) and adds to them,
   one direction at a time in pivot order: each is fitted from the last accepted solution and
   kept only when the residual sum of squares falls by more than the noise explains (a
   likelihood-ratio test: more than the 0.999 quantile of chi-square with one degree of
   freedom, times the residual variance per row, floored at round-off); then steps 3-5 run
   again on it (at most twice). What the
   columns move with and the condition number are recomputed at the solution for the
   report.
3. **Which columns to fit.** Without priors, the identified ones. With priors, the
   *informative* ones among them
   (:func:`~adaptkin.calibration.geometric_directions.informative_columns`): a column is
   fitted only when the data determine it better than its prior does (its standard deviation
   from the residual noise, given the columns before it in pivot order, below its prior
   sigma); the others are held at the prior mean (:attr:`GeometryFit.weak`). The
   selection is redone at each solution, with the noise of that fit, until it no longer
   changes.
4. **Levenberg-Marquardt** on the fitted columns only, every other column held where step 1
   left it, so that dependent directions never move: each step is the least-squares solution
   of the linearised system with the prior rows and a damping ``lambda``
   (:func:`adaptkin.calibration.geometric_lm.levenberg_marquardt`), accepted when the cost
   decreases (``lambda`` shrinks) and retried with a larger ``lambda`` otherwise, until the
   step is below ``tolerance``. The priors' rows are scaled by the residual standard
   deviation per row (its degrees of freedom: rows minus fitted columns).
5. **Robust rule**: after the first converged pass, observations with a residual component
   beyond ``outlier_threshold`` robust standard deviations (``1.4826 MAD``) are dropped and the
   fit resumes, until the kept set no longer changes.
6. **Uncertainty**: ``cov = sigma^2 (J_F^T J_F + sigma^2 P_F)^-1`` on the fitted columns ``F``
   (zero elsewhere), ``sigma`` the residual standard deviation per row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from adaptkin.calibration.batch import MAD_TO_STD
from adaptkin.calibration.geometric_directions import (
    condition_number,
    identifiable_columns,
    identified_columns,
    informative_columns,
    keeping_first,
    mounting_rotations,
    pivot_order,
    relative_combinations,
    tool_rotations,
)
from adaptkin.calibration.geometric_lm import covariance, levenberg_marquardt, predict, residuals
from adaptkin.calibration.geometric_registration import registered, registered_tool, registration
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "PRIOR_SIGMAS",
    "FitSettings",
    "GeometryFit",
    "fit_geometry",
    "identifiable_columns",
    "predict",
    "registration",
]

#: A residual per row below this [m or rad x m/rad] is round-off: the floor of the noise in the
#: likelihood-ratio test of directions that open at the solution.
ROUND_OFF_ROW = 1e-12

#: Default prior standard deviations per kind [m, rad or rad/Nm], used when priors are on; a
#: compliance of 1 mrad/Nm is a stiffness of 1000 Nm/rad, the deflection 10 mrad under 10 Nm.
PRIOR_SIGMAS: dict[str, float] = {
    "translation": 1e-3,
    "rotation": 2e-3,
    "offset": 1e-2,
    "compliance": 1e-3,
}


@dataclass(frozen=True)
class FitSettings:
    """Choices of the batch fit.

    Attributes:
        orientation_weight: ``w_R`` [m/rad]: an orientation error of 1 rad weighs as much as a
            position error of ``w_R`` metres (0.1 m/rad: 1 mrad ~ 0.1 mm).
        priors: Prior standard deviation per kind (``translation``, ``rotation``, ``offset``,
            ``base``, ``marker``, ``compliance``) [m, rad or rad/Nm]; a kind not given has no
            prior. None: no priors.
        rcond: A pivot of the scaled QR below ``rcond`` times the largest marks a column as not
            identifiable.
        outlier_threshold: Robust rejection threshold [robust standard deviations]; None: off.
        max_iterations: Upper bound on Gauss-Newton steps.
        tolerance: Stop when the largest step is below this [m or rad].
    """

    orientation_weight: float = 0.1
    priors: Mapping[str, float] | None = None
    rcond: float = 1e-6
    outlier_threshold: float | None = 5.0
    max_iterations: int = 50
    tolerance: float = 1e-12

    def __post_init__(self) -> None:
        if not (np.isfinite(self.orientation_weight) and self.orientation_weight >= 0):
            raise InvalidArgument("orientation_weight", "must be finite and >= 0 [m/rad]")
        if not 0 < self.rcond < 1:
            raise InvalidArgument("rcond", f"must be in (0, 1), got {self.rcond}")
        for kind, sigma in (self.priors or {}).items():
            if not (np.isfinite(sigma) and sigma > 0):
                raise InvalidArgument("priors", f"{kind}: sigma must be finite and > 0")


@dataclass
class GeometryFit:
    """Result of :func:`fit_geometry`.

    Attributes:
        theta: Estimate (p,).
        std: Standard deviations (p,) of the minimum-norm estimate.
        cov: Covariance (p, p).
        identified: Indices of the identified (base) columns, in pivot order.
        dependent: Indices not identifiable on their own from the data.
        combinations: For each dependent column, ``{identified column: coefficient}`` of the
            (scaled) combination it moves with.
        condition: Condition number of the identified, scaled Jacobian.
        sigma: Residual standard deviation per row [m].
        rms: RMS position error over the kept observations [m].
        keep: Mask (K,) of the observations kept by the robust rule.
        iterations: Gauss-Newton steps taken.
        converged: Whether the last Levenberg-Marquardt run (the one that gave ``theta``)
            converged; False: it stopped at ``FitSettings.max_iterations`` steps, still moving
            (weakly determined directions wandering along a flat valley of the cost).
        names: Parameter names.
        fitted: Indices of the columns the fit moved (the identified ones; with priors, the
            informative ones, :func:`~adaptkin.calibration.geometric_directions.
            informative_columns`); every other column stays at its start.
        weak: Identifiable columns left out under priors: ``{column: standard deviation from
            the data / prior sigma}`` (> 1).
    """

    theta: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    identified: list[int]
    dependent: list[int]
    combinations: dict[int, dict[int, float]]
    condition: float
    sigma: float
    rms: float
    keep: np.ndarray
    iterations: int
    converged: bool = True
    names: list[str] = field(default_factory=list)
    fitted: list[int] = field(default_factory=list)
    weak: dict[int, float] = field(default_factory=dict)


def fit_geometry(
    geometry: GeometricModel,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None = None,
    settings: FitSettings | None = None,
    theta0: Sequence[float] | np.ndarray | None = None,
    statistics: bool = True,
) -> GeometryFit:
    """Calibrate ``geometry`` on observations (module docstring).

    Args:
        geometry: The model and its selected parameters.
        q: Full configurations (K, nq).
        x: Measured points (K, 3) in the measurement frame [m].
        R: Measured orientations (K, 3, 3), for pose data; None for positions only.
        settings: Weights, priors, thresholds.
        theta0: Prior mean and start (p,); default zero (the nominal model).
        statistics: Also compute what the report needs beyond ``theta`` (the dependent
            columns' combinations, the condition number, the covariance); False leaves them
            empty, NaN and zero (cross-validation needs the estimate only).

    Raises:
        InvalidArgument: Shapes that do not match, or non-finite data.
        NotIdentifiable: The data determine no parameter.
    """
    s = settings or FitSettings()
    q, x = np.asarray(q, dtype=float), np.asarray(x, dtype=float)
    K = q.shape[0]
    if q.ndim != 2 or x.shape != (K, 3) or (R is not None and np.shape(R) != (K, 3, 3)):
        raise InvalidArgument(
            "x", f"need q (K, nq), x (K, 3), R (K, 3, 3); got {q.shape}, {x.shape}"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(x))):
        raise InvalidArgument("x", "non-finite configurations or measurements")
    p = geometry.size
    theta = np.zeros(p) if theta0 is None else geometry.check(theta0, "theta0").copy()
    prior_mean = theta.copy()
    base_rot = [
        k for k, par in enumerate(geometry.parameters) if par.kind == "base" and par.axis >= 3
    ]
    base_tr = [
        k for k, par in enumerate(geometry.parameters) if par.kind == "base" and par.axis < 3
    ]
    if len(base_rot) == 3 and len(base_tr) == 3:
        theta = registered(geometry, theta, q, x, base_tr, base_rot)
    tool = [] if R is None else tool_rotations(geometry)
    if tool:
        theta = registered_tool(geometry, theta, q, np.asarray(R, dtype=float), tool)
    sigmas = np.full(p, np.inf)
    for k, parameter in enumerate(geometry.parameters):
        if s.priors and parameter.kind in s.priors and k not in tool:
            sigmas[k] = s.priors[parameter.kind]
    keep = np.ones(K, dtype=bool)
    data = (q, x, R, s.orientation_weight)
    mounting = [] if R is None else mounting_rotations(geometry)
    frame = [k for k, par in enumerate(geometry.parameters)
             if par.kind in ("base", "marker") or k in mounting]  # fmt: skip
    if frame and len(frame) < p:  # register the marker with the base, at the nominal joints
        theta = levenberg_marquardt(geometry, theta, data, keep, sigmas, prior_mean, s, frame)[0]
    start = theta.copy()
    r, J = residuals(geometry, theta, *data)
    m = r.shape[1]
    weights, keys = pivot_order(geometry, q)
    priored = bool(np.any(np.isfinite(sigmas)))
    identified = identified_columns(J.reshape(K * m, p), s.rcond, weights, keys)
    if not identified:
        raise NotIdentifiable("the data determine none of the selected parameters", geometry.names)
    fitted, iterations = list(identified), 0
    ratios: dict[int, float] = {}
    for _structure in range(3):
        for _round in range(10):
            for _selection in range(5):
                theta, r, J, steps, converged = levenberg_marquardt(
                    geometry, start, data, keep, sigmas, prior_mean, s, fitted
                )
                iterations += steps
                if not priored:
                    break
                chosen, ratios = _informative(J[keep].reshape(-1, p), r[keep], sigmas, s.rcond,
                                              identified, fitted)  # fmt: skip
                if set(chosen) == set(fitted):
                    break
                fitted = chosen
            if s.outlier_threshold is None:
                break
            kept = r[keep].ravel()
            scale = max(MAD_TO_STD * float(np.median(np.abs(kept - np.median(kept)))), 1e-12)
            new_keep = np.all(np.abs(r) <= s.outlier_threshold * scale, axis=1)
            if np.array_equal(new_keep, keep) or new_keep.sum() * m <= len(fitted):
                break
            keep = new_keep
        # step 2 again at the solution: directions that its distance from the start opens
        grown = _grown(geometry, theta, data, keep, sigmas, prior_mean, s, identified, r, J,
                       weights, keys)  # fmt: skip
        if grown is None:
            break
        identified, (theta, r, J, steps, converged) = grown
        fitted, start = list(identified), theta.copy()
        iterations += steps
    weak = {k: ratios.get(k, float("nan")) for k in identified if k not in fitted}
    Jf = J[keep].reshape(-1, p)
    dependent = sorted(set(range(p)) - set(identified))
    rows = r[keep].ravel()
    sigma = float(np.sqrt(rows @ rows / max(rows.size - len(fitted), 1)))
    cov = np.zeros((p, p))
    combinations: dict[int, dict[int, float]] = {}
    condition = float("nan")
    if statistics:
        combinations = relative_combinations(Jf, identified, dependent)
        condition = condition_number(Jf[:, identified])
        cov[np.ix_(fitted, fitted)] = covariance(Jf[:, fitted], sigma, sigmas[fitted], s.rcond)
    rms = float(np.sqrt(np.mean(np.sum(r[keep][:, :3] ** 2, axis=1))))
    return GeometryFit(
        theta=theta, std=np.sqrt(np.maximum(np.diag(cov), 0.0)), cov=cov,
        identified=identified, dependent=dependent, combinations=combinations,
        condition=condition, sigma=sigma, rms=rms, keep=keep, iterations=iterations,
        converged=converged, names=list(geometry.names), fitted=fitted, weak=weak,
    )  # fmt: skip


def _grown(
    geometry: GeometricModel, theta: np.ndarray, data: tuple, keep: np.ndarray,
    sigmas: np.ndarray, prior_mean: np.ndarray, s: FitSettings, identified: list[int],
    r: np.ndarray, J: np.ndarray, weights: np.ndarray, keys: np.ndarray,
) -> tuple[list[int], tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]] | None:  # fmt: skip
    """Step 2 redone at a solution ``theta`` (module docstring; ``r``, ``J`` its residuals and
    Jacobian, as the last Levenberg-Marquardt pass left them): when the identified set grows
    there, the new directions are tried one at a time in pivot order (the best determined
    first), each fitted from the last accepted solution and kept only if the residual sum of
    squares falls by more than the noise explains (likelihood ratio, chi-square at 0.999 with
    one degree of freedom; the residual variance per row floored at ``ROUND_OFF_ROW**2``, below
    which a residual is round-off). One at a time, so that a direction separated only by
    second-order effects, whose fit does not lower the residual, is not let in by, nor keeps
    out, a real one. The larger set and its fit (its steps the sum over the trials); else
    None."""
    from scipy.stats import chi2

    p = geometry.size
    again = identified_columns(J[keep].reshape(-1, p), s.rcond, weights,
                               keeping_first(keys, identified))  # fmt: skip
    if len(again) <= len(identified) or not set(identified) <= set(again):
        return None
    threshold = float(chi2.ppf(0.999, 1))
    current, accepted, steps = list(identified), None, 0
    before = r[keep].ravel()
    for column in again[len(identified) :]:
        start = theta if accepted is None else accepted[0]
        trial = levenberg_marquardt(
            geometry, start, data, keep, sigmas, prior_mean, s, current + [column]
        )
        steps += trial[3]
        after = trial[1][keep].ravel()
        noise = max(float(after @ after) / max(after.size - len(current) - 1, 1), ROUND_OFF_ROW**2)
        if float(before @ before - after @ after) > threshold * noise:
            current, accepted, before = current + [column], trial, after
    if accepted is None:
        return None
    return current, (accepted[0], accepted[1], accepted[2], steps, accepted[4])


def _informative(
    J: np.ndarray, r: np.ndarray, sigmas: np.ndarray, rcond: float, identified: list[int],
    fitted: list[int],
) -> tuple[list[int], dict[int, float]]:  # fmt: skip
    """Step 3 at a solution: the informative columns among the ``identified`` ones (the others
    never move), the noise estimated from the residuals ``r`` of the ``fitted`` ones."""
    rows = r.ravel()
    noise = float(np.sqrt(rows @ rows / max(rows.size - len(fitted), 1)))
    candidates = np.zeros_like(J)
    candidates[:, identified] = J[:, identified]
    return informative_columns(candidates, sigmas, noise, rcond)
