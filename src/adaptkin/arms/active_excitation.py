r"""Active excitation: the desired trajectory adapted during the run, segment after segment,
towards the directions the estimator's information lacks.

The active excitation follows a base trajectory ``q_b(t)`` (the designed excitation,
:mod:`adaptkin.arms.excitation_design`) plus, on each segment ``[t_i, t_i + T]``, a deviation
chosen at ``t_i``:

.. math::  q_d(t) = q_b(t) + d_i\, \beta\big((t - t_i) / T\big), \qquad
           \beta(s) = \sin^4(\pi s)

``beta`` and its first three derivatives vanish at both ends, so ``q_d`` stays three times
continuously differentiable and returns to the base at every segment's end: the active motion
can never drift away from the designed one (nor into a singularity it avoids). At ``t_i``,
:meth:`ActiveExcitation.observe` reads the information the controller's estimator holds, ``S``
(the sum of ``W^T W`` of the windows and ``Y^T Y`` of the absolute points,
:class:`adaptkin.estimation.history_stack.InformationSum`), and picks ``d_i`` among ``d = 0``
(the base itself) and ``candidates`` seeded random directions, each scaled to the largest
multiple that keeps the position, velocity and acceleration limits
(:class:`~adaptkin.arms.excitation_design.ExcitationLimits`) at 65 times of the segment (the
base keeps them, so a multiple in ``[0, 1]`` does, the constraints being linear in it; then
95 % of it, for the motion between those times) and
halved until the singularity margin (``lambda_min(J J^T)`` of the nominal task Jacobian) holds
there too. The kept one maximises the criterion of the information predicted after the segment,

.. math::  F = S + \frac{N}{K} \sum_k Y(q_k)^T Y(q_k)

from ``K`` probe configurations ``q_k`` of the segment (``N = T * rate`` samples, each an
absolute point): by default the predicted held-out error, ``-tr(M F^{-1})`` (the designed
excitation's criterion, :func:`adaptkin.arms.excitation_design.held_out_weight`), or
``lambda_min(F)``. As every excitation here, ``x_d = f_nominal(q_d(t))``, so the task stays
reachable and is tracked as with a fixed excitation: only the joint motion changes.

What ``S``, ``Y`` and ``M`` are comes from an information ``source``
(:mod:`adaptkin.arms.active_information`): by default the translation model's
(:class:`~adaptkin.arms.active_information.TranslationSource`: ``Y(q)``, ``M`` fixed); for the
full geometric model, :class:`~adaptkin.arms.active_information.GeometricSource`, whose ``S``
is the re-linearised information on the identified columns and whose ``Y`` and ``M`` are taken
at the controller's current estimate, read at each segment's start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from adaptkin.arms.active_information import InformationSource, TranslationSource
from adaptkin.arms.excitation_design import ExcitationLimits, manipulability_margin
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.sim.fourier_excitation import FourierExcitation
from adaptkin.sim.trajectories import NominalJointTrajectory

__all__ = ["ActiveExcitation", "bump"]


def bump(s: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``beta(s / T) = sin^4(pi s / T)`` and its first two time derivatives at ``s`` [s] in
    ``[0, T]`` (``T = duration``); all vanish at ``s = 0`` and ``s = T``."""
    w = np.pi / duration
    sin, cos = np.sin(w * np.asarray(s, float)), np.cos(w * np.asarray(s, float))
    value = sin**4
    first = 4.0 * w * sin**3 * cos
    second = w * w * (12.0 * sin**2 * cos**2 - 4.0 * sin**4)
    return value, first, second


@dataclass
class ActiveExcitation(NominalJointTrajectory):
    """The active excitation (module docstring).

    Args:
        regressor: Regressor of the nominal model, the estimated parameters and the task (its
            nominal task Jacobian gives the singularity margin; with the default ``source``,
            its ``Y`` the information).
        base: The base trajectory (within ``limits``), e.g. the designed excitation.
        limits: Position, velocity and acceleration limits.
        segment: Segment length ``T`` [s].
        candidates: Random deviation directions per segment (besides none).
        rate: Samples per second the estimator sees [Hz] (each an absolute point).
        margin: Smallest ``lambda_min(J J^T)`` [m^2/rad^2] of the nominal task Jacobian kept.
        probes: Probe times per segment (the information).
        seed: Seed of the candidates.
        criterion: ``"heldout"`` (the predicted held-out error ``tr(M F^-1)``, ``M`` =
            ``weight``, :func:`adaptkin.arms.excitation_design.held_out_weight`) or
            ``"lambda_min"``.
        weight: ``M`` (p, p) of the ``heldout`` criterion (the default ``source``'s).
        source: What the information ``S``, ``Y`` and ``M`` are
            (:class:`~adaptkin.arms.active_information.InformationSource`); default the
            translation model's, :class:`~adaptkin.arms.active_information.TranslationSource`
            of ``regressor`` and ``weight``.

    Attributes:
        chosen: Per segment, its start [s], the deviation's size ``max |d_i|`` [rad] and the
            ``lambda_min`` predicted after it.
    """

    regressor: KinematicRegressor
    base: FourierExcitation
    limits: ExcitationLimits
    segment: float = 0.5
    candidates: int = 16
    rate: float = 1000.0
    margin: float = 0.0
    probes: int = 8
    seed: int = 0
    criterion: str = "heldout"
    weight: np.ndarray | None = None
    source: InformationSource | None = None
    chosen: list[tuple[float, float, float]] = field(default_factory=list, init=False)
    _deviations: list[np.ndarray] = field(default_factory=list, init=False, repr=False)
    _cache: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.criterion not in ("heldout", "lambda_min"):
            raise InvalidArgument(
                "criterion", f"must be 'heldout' or 'lambda_min', got {self.criterion!r}"
            )
        if self.source is None:
            self.source = TranslationSource(self.regressor, self.weight)
        if self.criterion == "heldout" and self.source.weight is None:
            raise InvalidArgument("weight", "the heldout criterion needs its weight M")
        if not (np.isfinite(self.segment) and self.segment > 0):
            raise InvalidArgument("segment", f"must be > 0 s, got {self.segment}")
        self.reset()

    def reset(self) -> None:
        """Forget the deviations chosen so far (the next run starts again)."""
        self._rng = np.random.default_rng(self.seed)
        self._deviations, self.chosen, self._cache = [], [], None
        self._source.reset()
        p = self._source.size
        self._information = np.zeros((p, p))

    def observe(self, t: float, controller: Any) -> None:
        """Before the sample at ``t`` [s]: at a segment's start, choose its deviation from the
        controller's information (``source.current(controller)``: ``controller.stack.S``, and
        for the full model the estimate it is taken at); at ``t = 0``, start afresh."""
        if t <= 0.0 and self._deviations:
            self.reset()
        if t >= len(self._deviations) * self.segment - 1e-9:
            self._choose(self._source.current(controller))

    @property
    def _source(self) -> InformationSource:
        assert self.source is not None  # set in __post_init__
        return self.source

    def _motion(
        self, t_start: float, d: np.ndarray, s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base's motion at ``t_start + s`` (len(s), n) and the deviation's parts."""
        base = [self.base.joint_motion(t_start + float(x)) for x in s]
        q, v, a = (np.array(part) for part in zip(*base, strict=True))
        b, b1, b2 = bump(s, self.segment)
        return q + np.outer(b, d), v + np.outer(b1, d), a + np.outer(b2, d)

    def _largest_multiple(self, t_start: float, d: np.ndarray, s: np.ndarray) -> float:
        """Largest ``alpha`` in ``[0, 1]`` with ``alpha d`` within the limits at ``s``."""
        lim = self.limits
        q, v, a = self._motion(t_start, np.zeros_like(d), s)
        b, b1, b2 = bump(s, self.segment)
        alpha = 1.0
        for base, part, lower, upper in (
            (q, np.outer(b, d), lim.lower, lim.upper),
            (v, np.outer(b1, d), -lim.velocity, lim.velocity),
            (a, np.outer(b2, d), -lim.acceleration, lim.acceleration),
        ):
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(part > 0, (upper - base) / part, (lower - base) / part)
            room = np.where(np.abs(part) > 0, room, np.inf)
            alpha = min(alpha, float(np.max([np.min(room), 0.0])))
        return alpha

    def _choose(self, S: np.ndarray) -> None:
        T, n = self.segment, self.base.q0.size
        t_start = len(self._deviations) * T
        dense = np.linspace(0.0, T, 8 * self.probes + 1)
        scale = self.limits.velocity * T / 2.0
        options = [np.zeros(n)]
        for _ in range(self.candidates):
            d = self._rng.uniform(-1.0, 1.0, n) * scale
            d = d * 0.95 * self._largest_multiple(t_start, d, dense)  # 5 % between the times
            for _ in range(4):  # halve until the singularity margin holds
                q = self._motion(t_start, d, dense)[0]
                if self.margin <= 0 or self._margin(q) >= self.margin:
                    options.append(d)
                    break
                d = d / 2.0
        best, best_score, predicted = options[0], -np.inf, S
        for d in options:
            F = S + self.segment_information(t_start, d)
            score = self._score(F)
            if score > best_score:
                best, best_score, predicted = d, score, F
        self._deviations.append(best)
        self._information = predicted
        self.chosen.append(
            (t_start, float(np.max(np.abs(best))), float(np.linalg.eigvalsh(predicted)[0]))
        )

    def _margin(self, Q: np.ndarray) -> float:
        """Smallest ``lambda_min(J J^T)`` [m^2/rad^2] of the nominal task Jacobian at ``Q``."""
        return float(manipulability_margin(self.regressor, Q, gradient=False)[0].min())

    def _score(self, F: np.ndarray) -> float:
        """``lambda_min(F)``, or ``-tr(M (F + eps I)^-1)`` (``eps = 1e-12 tr(F) / p``, for a
        still singular ``F``)."""
        if self.criterion == "lambda_min":
            return float(np.linalg.eigvalsh(F)[0])
        eps = 1e-12 * max(float(np.trace(F)), 1e-300) / F.shape[0]
        weight = np.asarray(self._source.weight)
        return -float(np.trace(np.linalg.solve(F + eps * np.eye(F.shape[0]), weight)))

    def segment_information(self, t_start: float, d: np.ndarray) -> np.ndarray:
        """The information (p, p) predicted from the segment starting at ``t_start`` [s] with
        deviation ``d`` (n,): ``N / K sum_k Y(q_k)^T Y(q_k)`` at ``K`` probe times (``Y`` the
        ``source``'s rows)."""
        T = self.segment
        Q = self._motion(t_start, d, (np.arange(self.probes) + 0.5) * (T / self.probes))[0]
        return (T * self.rate / len(Q)) * self._source.segment_sum(Q)

    @property
    def deviations(self) -> list[np.ndarray]:
        """The deviations ``d_i`` (n,) [rad] chosen so far (copies)."""
        return [d.copy() for d in self._deviations]

    def joint_motion(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired ``q``, ``qdot``, ``qddot`` (n,) at ``t`` [s]; segments no controller
        observed are chosen with the information predicted from the segments before."""
        index = int(max(t, 0.0) // self.segment)
        while index >= len(self._deviations):
            self._choose(self._information)
        t_start = index * self.segment
        q, v, a = self._motion(t_start, self._deviations[index], np.array([t - t_start]))
        return q[0], v[0], a[0]

    def joint_sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``q_d(t)`` (n,) [rad] and ``qdot_d(t)`` (n,) [rad/s]."""
        q, v, _ = self.joint_motion(t)
        return q, v
