r"""Designed excitation for online identification: a joint Fourier series that maximises the
information of the identified combinations within joint position, velocity and acceleration
limits (Swevers, Ganseman, Tukel, De Schutter & Van Brussel 1997, for dynamic parameters; here
for the kinematic ones).

The information is that of the estimator's absolute points (docs/method.md, "Designed and active
excitation"): over ``K`` samples ``q_k = q(t_k)`` of one period of the trajectory
(:class:`~adaptkin.sim.fourier_excitation.FourierExcitation`),

.. math::  F(c) = \frac{1}{K} \sum_k Y(q_k)^T Y(q_k)

on the position rows of the regressor of the *estimated* parameters (the base parameters of the
identifiability analysis), so ``sigma^2 F^{-1} / K`` is the covariance of their least-squares
estimate under noise ``sigma``. The criterion is, by default, ``-log tr(M F^-1)``
(I-optimality: ``M`` the mean ``Y^T Y`` over random configurations within the joint limits,
:func:`held_out_weight`, so ``sigma^2 tr(M F^-1) / N`` is the predicted mean squared held-out
error), or ``log det F`` (D-optimality, Swevers' choice) or ``lambda_min(F)`` (E-optimality,
the paper's excitation measure). Its gradient is exact:
``dY/dq_j = B[:, :, j]`` (``W = B tau``, :class:`adaptkin.model.regressor.Kinematics`), so
``d log det F / d q_kj = (2 / K) sum (Y_k F^-1) * B_k[:, :, j]``, and ``q_k`` is linear in the
coefficients (:func:`~adaptkin.sim.fourier_excitation.fourier_basis`).

Constraints, all linear in the coefficients and imposed at the ``K`` times: the position limits
(:class:`ExcitationLimits`: the URDF's, within ``q0 +- span``, overridable), the velocity limits
(the URDF's, overridable) and acceleration limits (not in URDFs: :data:`DEFAULT_ACCELERATION`,
overridable); and a start at rest, ``qdot(0) = 0``; the optimiser keeps within 97 % of each
limit at its samples. The smallest singular value of the nominal task Jacobian must stay above
``min_sigma_ratio`` of its value at ``q0`` (as the default excitation,
:func:`adaptkin.arms.excitation.reachable_excitation`); this nonlinear constraint is an interior
log-barrier in the objective, ``-mu mean_k log g_k`` with ``g_k = log(lambda_min(J J^T)_k /
(1.5 margin)) > 0`` at the constraint samples (``mu = 0.05``), and a step that crosses it is
refused (the objective is then a large constant, so SLSQP's line search steps back): every
iterate keeps the margin. (Given to SLSQP as a constraint instead, the iterates crossed
singularities and the final scaling back to the margin lost most of the motion.) The optimiser is
SLSQP (scipy) from seeded feasible random starts (scaled as a whole into the limits; when
every one leaves the information singular, as many again with each joint scaled to its own
limits: a prismatic joint's 0.2 m beside revolute joints' radians held the whole start still),
and again from the result scaled back within
the limits when it had to be scaled by less than 0.95; the best design is then checked on a grid
ten times finer, and scaled down if a limit or the margin is passed between the samples.

The default period, 10 s with 8 harmonics (0.1-0.8 Hz), is the accuracy study's run: at given
velocity limits a lower fundamental frequency allows larger excursions (``q - q0 = a / w
sin(w t)``), and the held-out configurations span the whole joint ranges.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from adaptkin.arms.excitation_information import (
    CRITERIA,
    held_out_weight,
    information_criterion,
    information_value,
    manipulability_margin,
    regressors_at,
)
from adaptkin.arms.excitation_limits import (
    DEFAULT_ACCELERATION,
    ExcitationLimits,
    excitation_limits,
    limit_constraints,
)
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.fourier_excitation import FourierExcitation, fourier_basis

__all__ = [
    "CRITERIA",
    "DEFAULT_ACCELERATION",
    "ExcitationDesign",
    "ExcitationLimits",
    "design_excitation",
    "excitation_limits",
    "held_out_weight",
    "information_criterion",
    "manipulability_margin",
]

#: The objective's value for a singular information (SLSQP needs a finite number).
_SINGULAR = 1e6
#: Fraction of each position, velocity and acceleration limit the optimiser may use at its
#: constraint samples, and factor on the singular-value margin it keeps there: between the
#: samples the motion goes a little further, and the fine check would otherwise scale it down.
_SAFETY = 0.97
_MARGIN_SAFETY = 1.5
#: Weight of the log-barrier of the singular-value margin in the objective.
_BARRIER = 0.05


@dataclass(frozen=True)
class ExcitationDesign:
    """A designed excitation and what the design found.

    Attributes:
        trajectory: The excitation.
        limits: The limits it keeps.
        criterion: ``"heldout"``, ``"logdet"`` or ``"lambda_min"``.
        value: The criterion of the design's information.
        information: ``F`` (p, p) over one period (module docstring).
        scale: The factor the optimum was scaled by (1 unless a check shrank it).
        seconds: Time the design took [s].
    """

    trajectory: FourierExcitation
    limits: ExcitationLimits
    criterion: str
    value: float
    information: np.ndarray
    scale: float
    seconds: float


def design_excitation(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    q0: np.ndarray,
    limits: ExcitationLimits | None = None,
    frequency: float = 0.1,
    harmonics: int = 8,
    criterion: str = "heldout",
    horizons: tuple[float, ...] = (2.0,),
    horizon_weight: float = 2.0,
    samples: int = 100,
    constraint_samples: int = 100,
    starts: int = 3,
    seed: int = 0,
    maxiter: int = 100,
    min_sigma_ratio: float = 0.3,
    source: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    weight: np.ndarray | None = None,
) -> ExcitationDesign:
    """Optimise a joint Fourier series for the information of ``parameters`` (module
    docstring).

    The objective is the criterion over one period plus ``horizon_weight`` times the criterion
    over each of ``horizons`` (the information gathered in the first seconds: how soon the
    estimate converges).

    Args:
        robot, parameters, task: The nominal robot, the estimated parameters and the task.
        q0: Start (n,) [rad] (e.g. :func:`adaptkin.model.starts.choose_start`).
        limits: Default :func:`excitation_limits` (the URDF's).
        frequency: Base frequency [Hz]; the trajectory's period is ``1 / frequency``.
        harmonics: Harmonics per joint.
        criterion: ``"heldout"`` (I-optimality: ``-log tr(M F^-1)``, :func:`held_out_weight`),
            ``"logdet"`` or ``"lambda_min"``.
        horizons: Early horizons [s] whose information is maximised too.
        horizon_weight: Weight of each horizon's criterion against the period's.
        samples: Times per period at which the information is evaluated (and as many in each
            horizon).
        constraint_samples: Times per period at which the limits and the singular-value margin
            are imposed (then checked on a grid ten times finer).
        starts: Seeded random feasible starts of the optimiser; the best result is kept.
        seed: Seed of the starts.
        maxiter: SLSQP iterations per start.
        min_sigma_ratio: Smallest singular value of the nominal task Jacobian to keep along the
            trajectory, as a fraction of its value at ``q0``.
        source: Instead of the translation regressor's position rows, another model's
            whitened Jacobian ``A`` (K, m, r) and ``dA/dq`` (K, m, r, n) at active
            configurations (K, n), e.g. the full geometric model's,
            :class:`adaptkin.arms.excitation_geometric.GeometricInformation`.
        weight: The ``heldout`` criterion's ``M`` (r, r) with ``source`` (default
            :func:`held_out_weight` of ``parameters``).

    Raises:
        InvalidArgument: Unknown criterion, a frequency, harmonics or samples out of range, or
            parameters whose information stays singular (not identifiable combinations).
    """
    began = time.perf_counter()
    if criterion not in CRITERIA:
        raise InvalidArgument(
            "criterion", f"must be one of {', '.join(CRITERIA)}, got {criterion!r}"
        )
    period = 1.0 / frequency if frequency > 0 else np.nan
    if not np.isfinite(period) or harmonics < 1 or min(samples, constraint_samples) < 4:
        raise InvalidArgument(
            "frequency, harmonics, samples",
            f"need frequency > 0 Hz, harmonics >= 1, samples >= 4; got {frequency}, "
            f"{harmonics}, {samples}, {constraint_samples}",
        )
    if any(not (0 < horizon <= period) for horizon in horizons):
        raise InvalidArgument("horizons", f"must lie in (0, {period}] s, got {horizons}")
    q0 = np.asarray(q0, dtype=float)
    regressor = KinematicRegressor(robot, parameters, task)
    limits = excitation_limits(robot, task, q0) if limits is None else limits
    M = None
    if criterion == "heldout":
        M = held_out_weight(robot, parameters, task, seed=seed) if weight is None else weight

    def translations(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Y, B, _ = regressors_at(regressor, Q)
        return Y, B

    information = translations if source is None else source

    n, width = task.n_joints, 2 * harmonics
    windows = [np.arange(samples) * (h / samples) for h in (period, *horizons)]
    times = np.concatenate(windows)
    P = fourier_basis(times, frequency, harmonics)[0]
    slices = np.cumsum([0] + [len(w) for w in windows])
    check = np.arange(constraint_samples) * (period / constraint_samples)
    P_check = fourier_basis(check, frequency, harmonics)[0]
    G, h, E = limit_constraints(check, frequency, harmonics, q0, limits)
    J0 = regressor.evaluate(task.configuration(q0)).J_nominal
    margin = (min_sigma_ratio * float(np.linalg.svd(J0, compute_uv=False)[-1])) ** 2

    def joints(c: np.ndarray, basis: np.ndarray) -> np.ndarray:
        return q0 + basis @ c.reshape(n, width).T  # (K, n)

    def chain(basis: np.ndarray, gradient: np.ndarray) -> np.ndarray:
        return (basis.T @ gradient).T.reshape(-1)  # d/dq (K, n) -> d/dc, joint after joint

    def objective(c: np.ndarray) -> tuple[float, np.ndarray]:
        Y, B = information(joints(c, P))
        total, gradient = 0.0, np.zeros((len(times), n))
        for k, (a, b) in enumerate(zip(slices[:-1], slices[1:], strict=True)):
            value, part, _ = information_value(Y[a:b], B[a:b], criterion, M)
            if not np.isfinite(value):
                return _SINGULAR, np.zeros_like(c)
            weight = 1.0 if k == 0 else horizon_weight
            total += weight * value
            gradient[a:b] = weight * part
        return -total, -chain(P, gradient)

    fine = np.arange(10 * constraint_samples) * (period / (10 * constraint_samples))
    G_fine, h_fine, _ = limit_constraints(fine, frequency, harmonics, q0, limits)
    P_fine = fourier_basis(fine[::2], frequency, harmonics)[0]
    # rows scaled to their bounds; the optimiser keeps within SAFETY of them (between the
    # samples the motion may go a little further; the fine check below holds the limits)
    G_n, h_n = G / h[:, None], np.full_like(h, _SAFETY)

    def feasible_scale(c: np.ndarray) -> float:
        """Largest ``s <= 1`` (by factors of 0.9) with ``s c`` within the limits on the fine
        grid and the singular-value margin kept (``s = 0`` is ``q0``: feasible)."""
        scale = min(1.0, 1.0 / max(float(np.max((G_fine @ c) / h_fine)), 1e-300))
        for _ in range(60):
            if manipulability_margin(regressor, joints(scale * c, P_fine))[0].min() >= margin:
                return scale
            scale *= 0.9
        return 0.0

    constraints = [
        {"type": "ineq", "fun": lambda c: h_n - G_n @ c, "jac": lambda c: -G_n},
        {"type": "eq", "fun": lambda c: E @ c, "jac": lambda c: E},
    ]

    def barrier_objective(c: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective plus ``-mu mean_k log g_k``, ``g_k = log(lambda_min(J J^T) /
        (safety margin)) > 0`` at the constraint samples: an interior (log-barrier) treatment
        of the singular-value margin, so every iterate keeps it (SLSQP's own treatment of a
        nonlinear constraint lets iterates cross singularities, and the scaling back to the
        margin then loses most of the motion)."""
        values, dvalues = manipulability_margin(regressor, joints(c, P_check))
        g = np.log(np.maximum(values, 1e-300) / (_MARGIN_SAFETY * margin))
        if np.any(g <= 0.0):
            return _SINGULAR, np.zeros_like(c)
        value, gradient = objective(c)
        dg = dvalues / values[:, None] / g[:, None]  # d log g / dq (K, n)
        rows = np.zeros(n * width)
        for j in range(n):
            rows[j * width : (j + 1) * width] = P_check.T @ dg[:, j]
        return value - _BARRIER * float(np.mean(np.log(g))), gradient - _BARRIER / len(g) * rows

    def optimise(c: np.ndarray) -> np.ndarray:
        return minimize(
            barrier_objective, c, jac=True, method="SLSQP", constraints=constraints,
            options={"maxiter": maxiter, "ftol": 1e-7},
        ).x  # fmt: skip

    def per_joint(c: np.ndarray) -> np.ndarray:
        """``c`` with each joint's coefficients scaled to its own limits on the fine grid
        (``G_fine`` is block-diagonal over joints, ``6 len(fine)`` rows each)."""
        load = ((G_fine @ c) / h_fine).reshape(n, -1).max(axis=1)
        return (c.reshape(n, width) / np.maximum(load, 1e-300)[:, None]).reshape(-1)

    # one BLAS thread: the rounding of a multi-threaded product moved SLSQP's path and so the
    # design (0.00613 against 0.00637 mm held out on the UR5's seed 0 with two threads)
    with threadpool_limits(limits=1, user_api="blas"):
        rng = np.random.default_rng(seed)
        best_c, best_value, scale = np.zeros(n * width), -np.inf, 0.0
        for start in range(2 * starts):
            if start == starts and np.isfinite(best_value):
                break
            c = rng.normal(size=(n, width))
            c[:, :harmonics] -= c[:, :harmonics].mean(axis=1, keepdims=True)  # qdot(0) = 0
            c = c.reshape(-1)
            if start >= starts:  # every start was singular: one joint's limits held all back
                c = per_joint(c)
            c *= 0.5 * feasible_scale(c)
            candidates = [c, optimise(c)]
            s = feasible_scale(candidates[-1])
            if s < 0.95:  # the optimum passed a limit or the margin: polish from within them
                candidates.append(optimise(s * candidates[-1]))
            for candidate in candidates:  # the optima, made feasible; or the start
                s = feasible_scale(candidate)
                value = -objective(s * candidate)[0]
                if value > max(best_value, -_SINGULAR):  # the sentinel: a singular information
                    best_c, best_value, scale = candidate, value, s
    if not np.isfinite(best_value):
        raise InvalidArgument(
            "parameters",
            "their information is singular along every trajectory tried: design for the "
            "identifiable combinations (IdentifiabilityReport.base_parameters)",
        )
    coefficients = (scale * best_c).reshape(n, width)
    trajectory = FourierExcitation(
        regressor, q0, coefficients[:, :harmonics], coefficients[:, harmonics:], frequency
    )
    Y, B = information(joints(scale * best_c, P[:samples]))
    value, _, F = information_value(Y, B, criterion, M)
    return ExcitationDesign(
        trajectory, limits, criterion, value, F, scale, time.perf_counter() - began
    )
