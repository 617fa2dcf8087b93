r"""Active excitation: the desired trajectory chosen during the run, segment after segment,
towards the directions the estimator's information lacks.

Every ``segment`` seconds (at ``t_i = i T``), :meth:`ActiveExcitation.observe` reads the
information the controller's estimator holds, ``S`` (the sum of ``W^T W`` of the windows and
``Y^T Y`` of the absolute points, :class:`adaptkin.estimation.history_stack.InformationSum`),
and picks the next segment among ``candidates`` joint motions: quintic polynomials per joint
from the desired state at ``t_i`` (position, velocity, acceleration: the desired joint motion
is twice continuously differentiable) to a seeded random state (a position within reach of the
velocity limit, a velocity within half of it, zero acceleration), plus one towards the state of
a base trajectory (the designed excitation) at ``t_i + T``. Candidates that leave the limits
(:class:`~adaptkin.arms.excitation_design.ExcitationLimits`) or come near a singularity of the
nominal task Jacobian (``lambda_min(J J^T)`` under the margin) at the probe times are dropped;
the kept one maximises

.. math::  \lambda_{min}\Big(S + \frac{N}{K} \sum_k Y(q_k)^T Y(q_k)\Big)

(its ``log det`` breaks ties), the information after the segment as predicted from ``K`` probe
configurations ``q_k`` of it (``N = T * rate`` samples, each an absolute point). As every
excitation here, ``x_d = f_nominal(q_d(t))``, so the task stays reachable and tracking behaves
as with a fixed excitation: only the choice of the next joint motion changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from adaptkin.arms.excitation_design import ExcitationLimits, manipulability_margin
from adaptkin.model.regressor import KinematicRegressor, Kinematics
from adaptkin.sim.fourier_excitation import FourierExcitation

__all__ = ["ActiveExcitation", "quintic"]


def quintic(
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    end: tuple[np.ndarray, np.ndarray, np.ndarray],
    duration: float,
) -> np.ndarray:
    """Coefficients (6, n) of ``q(s) = sum_i C[i] s^i``, ``s`` in ``[0, duration]`` [s], from
    the position, velocity and acceleration ``start`` to ``end`` (each (n,))."""
    (q0, v0, a0), (q1, v1, a1), T = start, end, duration
    C = np.zeros((6, np.size(q0)))
    C[0], C[1], C[2] = q0, v0, a0 / 2.0
    M = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    rhs = np.stack([q1 - q0 - v0 * T - a0 * T**2 / 2, v1 - v0 - a0 * T, a1 - a0])
    C[3:] = np.linalg.solve(M, rhs)
    return C


def _evaluate(C: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (len(s), n) of quintic ``C`` at times ``s``."""
    powers = np.vander(np.atleast_1d(s), 6, increasing=True)  # s^0..s^5
    i = np.arange(6)
    d1 = np.hstack([np.zeros((powers.shape[0], 1)), powers[:, :5] * i[1:]])
    d2 = np.hstack([np.zeros((powers.shape[0], 2)), powers[:, :4] * (i[2:] * i[1:5])])
    return powers @ C, d1 @ C, d2 @ C


@dataclass
class ActiveExcitation:
    """The active excitation (module docstring).

    Args:
        regressor: Regressor of the nominal model, the estimated parameters and the task.
        q0: Start (n,) [rad], at rest.
        limits: Position, velocity and acceleration limits.
        segment: Segment length ``T`` [s].
        candidates: Random candidates per segment (besides the one towards ``base``).
        rate: Samples per second the estimator sees [Hz] (each an absolute point).
        base: A trajectory whose state at ``t_i + T`` is one candidate's end (e.g. the
            designed excitation), or None.
        margin: Smallest ``lambda_min(J J^T)`` [m^2/rad^2] of the nominal task Jacobian kept.
        probes: Probe times per segment.
        seed: Seed of the candidates.

    Attributes:
        chosen: Per segment, its start [s] and the ``lambda_min`` predicted after it.
    """

    regressor: KinematicRegressor
    q0: np.ndarray
    limits: ExcitationLimits
    segment: float = 0.5
    candidates: int = 12
    rate: float = 1000.0
    base: FourierExcitation | None = None
    margin: float = 0.0
    probes: int = 8
    seed: int = 0
    chosen: list[tuple[float, float]] = field(default_factory=list, init=False)
    _segments: list[np.ndarray] = field(default_factory=list, init=False, repr=False)
    _cache: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.q0 = np.asarray(self.q0, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the segments chosen so far (the next run starts again from ``q0``)."""
        self._rng = np.random.default_rng(self.seed)
        self._segments, self.chosen, self._cache = [], [], None
        self._information: np.ndarray | None = None

    def observe(self, t: float, controller: Any) -> None:
        """Before the sample at ``t`` [s]: at a segment's start, choose it from the
        controller's information ``controller.stack.S``; at ``t = 0``, start afresh."""
        if t <= 0.0 and self._segments:
            self.reset()
        if t >= len(self._segments) * self.segment - 1e-9:
            S = np.array(controller.stack.S, dtype=np.float64)
            self._choose(S)

    def _state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The desired joint state at the end of the segments so far."""
        if not self._segments:
            zero = np.zeros_like(self.q0)
            return self.q0.copy(), zero, zero.copy()
        q, v, a = _evaluate(self._segments[-1], np.array([self.segment]))
        return q[0], v[0], a[0]

    def _choose(self, S: np.ndarray) -> None:
        T, lim, n = self.segment, self.limits, self.q0.size
        start = self._state()
        t_start = len(self._segments) * T
        ends = []
        if self.base is not None:
            q_b, v_b, a_b = self.base.joint_motion(t_start + T)
            ends.append((q_b, v_b, a_b))
        for _ in range(self.candidates):
            reach = 0.8 * lim.velocity * T
            q1 = np.clip(start[0] + self._rng.uniform(-1, 1, n) * reach, lim.lower, lim.upper)
            v1 = self._rng.uniform(-0.5, 0.5, n) * lim.velocity
            ends.append((q1, v1, np.zeros(n)))
        probe = (np.arange(self.probes) + 1) * (T / self.probes)
        dense = np.linspace(0.0, T, 4 * self.probes + 1)
        task, rows = self.regressor.task, self.regressor.task.position_rows
        best, best_score, predicted = None, (-np.inf, -np.inf), S
        for end in ends:
            C = quintic(start, end, T)
            q, v, a = _evaluate(C, dense)
            if (
                np.any(q < lim.lower - 1e-9) or np.any(q > lim.upper + 1e-9)
                or np.any(np.abs(v) > lim.velocity * (1 + 1e-9))
                or np.any(np.abs(a) > lim.acceleration * (1 + 1e-9))
            ):  # fmt: skip
                continue
            Q = _evaluate(C, probe)[0]
            if self.margin > 0 and manipulability_margin(self.regressor, Q)[0].min() < self.margin:
                continue
            Y = [self.regressor.evaluate(task.configuration(qk)).Y[rows] for qk in Q]
            F = S + (T * self.rate / len(Y)) * sum(y.T @ y for y in Y)
            eigenvalues = np.linalg.eigvalsh(F)
            score = (eigenvalues[0], float(np.sum(np.log(np.maximum(eigenvalues, 1e-300)))))
            if score > best_score:
                best, best_score, predicted = C, score, F
        if best is None:  # nothing feasible: come to rest where the last segment ended
            best = quintic(start, (start[0], np.zeros(n), np.zeros(n)), T)
        self._segments.append(best)
        self._information = predicted
        self.chosen.append((t_start, float(best_score[0])))

    def joint_motion(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired ``q``, ``qdot``, ``qddot`` (n,) at ``t`` [s]; segments not chosen yet (no
        controller observed them) are chosen with the information of the segments before."""
        index = int(max(t, 0.0) // self.segment)
        while index >= len(self._segments):
            self._choose(self._information_so_far())
        q, v, a = _evaluate(self._segments[index], np.array([t - index * self.segment]))
        return q[0], v[0], a[0]

    def _information_so_far(self) -> np.ndarray:
        """The information predicted after the segments so far (from zero)."""
        if self._information is None:
            p = len(self.regressor.parameters)
            return np.zeros((p, p))
        return self._information

    def joint_sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``q_d(t)`` (n,) [rad] and ``qdot_d(t)`` (n,) [rad/s]."""
        q, v, _ = self.joint_motion(t)
        return q, v

    def _kinematics(self, t: float) -> tuple[Kinematics, np.ndarray]:
        if self._cache is None or self._cache[0] != t:
            q_active, qdot = self.joint_sample(t)
            kin = self.regressor.evaluate(self.regressor.task.configuration(q_active))
            self._cache = (t, kin, qdot)
        return self._cache[1], self._cache[2]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``x_d = f_nominal(q_d(t))`` (m,) and ``xd_dot = J_nominal(q_d) qdot_d`` (m,)."""
        kin, qdot = self._kinematics(t)
        return kin.x_nominal.copy(), kin.J_nominal @ qdot

    def rotation(self, t: float) -> np.ndarray:
        """Desired orientation ``R_d(t)`` (3, 3) (nominal model)."""
        kin, _ = self._kinematics(t)
        return kin.pose.rotation.copy()
