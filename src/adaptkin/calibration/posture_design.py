r"""Static posture design: which N postures to measure, by D-optimality over a candidate set.

**Candidates.** ``count`` seeded uniform draws of the task's joints within their URDF limits
(:func:`adaptkin.calibration.identifiability.random_configurations`; unbounded joints in
``[-pi, pi]``), the others at ``task.q_locked``; with a :class:`~adaptkin.calibration.
self_collision.SelfCollision`, the configurations in self-collision are dropped and more are
drawn (:func:`candidate_postures`).

**Criterion.** The information of the identified combinations (:mod:`adaptkin.calibration.
information`), ``M(D) = sum_{k in D} B_k^T B_k`` with ``B_k = Sigma^{-1/2} A_{k,I}`` the whitened
Jacobian of posture ``k``; the design maximises ``log det M(D)`` over subsets ``D`` of ``N``
distinct candidates (D-optimality: it minimises the volume of the confidence ellipsoid of the
combinations, and is invariant to their units and to any reparametrisation ``beta -> T beta``).

**Optimiser** (:func:`d_optimal_design`):

1. *Greedy start*: from ``M_0 = eps I`` (``eps`` a millionth of the candidates' mean
   information per combination, so that the first postures can be ranked while ``M`` is still
   singular), add the candidate that most increases ``log det``,
   ``log det(M + B_c^T B_c) - log det M = log det(I + B_c M^{-1} B_c^T)``, ``N`` times;
2. *Fedorov exchange* (Fedorov 1972), from the greedy start and from a few seeded random
   starts (the best result is kept): with ``M`` of the chosen set (no ``eps``), evaluate every
   swap of a chosen posture ``i`` for a candidate ``j``; by the matrix determinant lemma, with
   ``G_ab = B_a M^{-1} B_b^T``,

   .. math::  \frac{\det(M - B_i^T B_i + B_j^T B_j)}{\det M} = (-1)^m
       \det\begin{bmatrix} I + G_{jj} & G_{ji} \\ G_{ij} & G_{ii} - I \end{bmatrix},

   make the best swap while it increases ``det M`` by more than ``tolerance`` (relative), at
   most ``max_exchanges`` times. Each pass costs ``O(C N m^2 r)``.

The result is a local optimum of the combinatorial problem (the exchange cannot undo a
starting choice that needs two simultaneous swaps); ``log det`` never decreases along it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.self_collision import SelfCollision
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["PostureDesign", "candidate_postures", "d_optimal_design", "log_det"]

#: Candidates evaluated at once in an exchange pass (memory: chunk * N * (2m)^2 floats).
_CHUNK = 256


def candidate_postures(
    robot: Robot,
    task: Task,
    count: int,
    seed: int,
    collision: SelfCollision | None = None,
    max_draws: int = 20,
) -> np.ndarray:
    """``count`` candidate full configurations (count, nq) (module docstring).

    Raises:
        InvalidArgument: ``count < 1``, or fewer than ``count`` collision-free draws among
            ``max_draws * count``.
    """
    if int(count) < 1:
        raise InvalidArgument("count", f"must be >= 1 candidate, got {count}")
    if collision is None:
        return random_configurations(robot, task, count, seed)
    kept: list[np.ndarray] = []
    for draw in range(max_draws):
        Q = random_configurations(robot, task, count, seed + 1_000_003 * draw)
        kept.extend(Q[collision.free(Q)])
        if len(kept) >= count:
            return np.array(kept[:count])
    raise InvalidArgument(
        "count",
        f"only {len(kept)} of {max_draws * count} random configurations are free of "
        "self-collision; check the collision geometry (or the SRDF)",
    )


def log_det(B: np.ndarray) -> float:
    """``log det(sum_k B_k^T B_k)`` for blocks (K, m, r); ``-inf`` if singular."""
    M = np.einsum("kmi,kmj->ij", B, B)
    sign, value = np.linalg.slogdet(M)
    return float(value) if sign > 0 else float("-inf")


@dataclass(frozen=True)
class PostureDesign:
    """A D-optimal choice of postures among candidates.

    Attributes:
        indices: Chosen candidates (N,), in the order they were chosen (exchanges in place).
        log_det: ``log det M`` of the design.
        greedy_log_det: ``log det M`` after the greedy start.
        exchanges: Swaps made by the exchange from the start that gave the result.
    """

    indices: np.ndarray
    log_det: float
    greedy_log_det: float
    exchanges: int


def _gram(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``V_c = L^{-1} B_c^T`` (C, r, m) for ``M = L L^T``: ``G_ab = V_a^T V_b``."""
    from scipy.linalg import solve_triangular

    C, m, r = B.shape
    V = solve_triangular(L, B.reshape(C * m, r).T, lower=True)  # (r, C m)
    return V.T.reshape(C, m, r).transpose(0, 2, 1)


def _greedy(B: np.ndarray, N: int) -> np.ndarray:
    C, m, r = B.shape
    scale = float(np.einsum("kmi,kmi->", B, B)) / (C * r)
    M = 1e-6 * max(scale, 1e-300) * np.eye(r)
    chosen: list[int] = []
    available = np.ones(C, dtype=bool)
    for _ in range(N):
        V = _gram(np.linalg.cholesky(M), B)
        G = np.einsum("cri,crj->cij", V, V) + np.eye(m)
        gain = np.linalg.slogdet(G)[1]
        gain[~available] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        available[best] = False
        M = M + B[best].T @ B[best]
    return np.array(chosen, dtype=int)


def _best_swap(B: np.ndarray, chosen: np.ndarray) -> tuple[float, int, int]:
    """``(det ratio, position in chosen, candidate)`` of the best single exchange."""
    C, m, r = B.shape
    M = np.einsum("kmi,kmj->ij", B[chosen], B[chosen])
    V = _gram(np.linalg.cholesky(M), B)  # (C, r, m)
    Vs = V[chosen]  # (N, r, m)
    Gii = np.einsum("nri,nrj->nij", Vs, Vs) - np.eye(m)  # (N, m, m)
    best = (1.0, -1, -1)
    outside = np.ones(C, dtype=bool)
    outside[chosen] = False
    sign = (-1.0) ** m
    for start in range(0, C, _CHUNK):
        Vj = V[start : start + _CHUNK]
        Gjj = np.einsum("cri,crj->cij", Vj, Vj) + np.eye(m)  # (c, m, m)
        Gji = np.einsum("cri,nrj->cnij", Vj, Vs)  # (c, N, m, m)
        c, n = Gji.shape[:2]
        block = np.empty((c, n, 2 * m, 2 * m))
        block[:, :, :m, :m] = Gjj[:, None]
        block[:, :, :m, m:] = Gji
        block[:, :, m:, :m] = Gji.transpose(0, 1, 3, 2)
        block[:, :, m:, m:] = Gii[None]
        ratio = sign * np.linalg.det(block)
        ratio[~outside[start : start + c]] = -np.inf
        j, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[j, i] > best[0]:
            best = (float(ratio[j, i]), int(i), start + int(j))
    return best


def _exchange(B: np.ndarray, chosen: np.ndarray, limit: int, tolerance: float) -> int:
    """Fedorov's exchange on ``chosen`` in place; returns the swaps made."""
    exchanges = 0
    while exchanges < limit:
        ratio, i, j = _best_swap(B, chosen)
        if i < 0 or ratio <= 1.0 + tolerance:
            break
        chosen[i] = j
        exchanges += 1
    return exchanges


def d_optimal_design(
    B: np.ndarray,
    N: int,
    max_exchanges: int | None = None,
    tolerance: float = 1e-9,
    restarts: int = 4,
    seed: int = 0,
) -> PostureDesign:
    """Choose ``N`` of the candidates' whitened blocks ``B`` (C, m, r) by D-optimality.

    The greedy start and ``restarts`` seeded random starts (those that determine every
    combination) are each improved by the exchange; the best result is returned.

    Args:
        B: :func:`adaptkin.calibration.information.information_blocks` of the candidates.
        N: Postures to choose, ``ceil(r / m) <= N <= C``.
        max_exchanges: Upper bound on exchanges per start (default ``10 N``).
        tolerance: Smallest relative increase of ``det M`` an exchange must bring.
        restarts: Random starts besides the greedy one.
        seed: Seed of the random starts.

    Raises:
        InvalidArgument: ``N`` out of range.
        NotIdentifiable: No ``N`` candidates determine every combination.
    """
    C, m, r = B.shape
    needed = -(-r // m)
    if not needed <= int(N) <= C:
        raise InvalidArgument(
            "N", f"{r} combinations measured {m} rows at a time need {needed} to {C} postures "
            f"(the candidates), got {N}"
        )  # fmt: skip
    greedy_start = _greedy(B, int(N))
    greedy = log_det(B[greedy_start])
    if not np.isfinite(greedy):
        raise NotIdentifiable(
            f"no {N} of the {C} candidates determine the {r} combinations",
            [],
            hint="draw more candidates, or measure more postures",
        )
    limit = 10 * int(N) if max_exchanges is None else int(max_exchanges)
    rng = np.random.default_rng(seed)
    starts = [greedy_start] + [rng.choice(C, int(N), replace=False) for _ in range(restarts)]
    best: tuple[float, np.ndarray, int] = (-np.inf, greedy_start, 0)
    for start in starts:
        if not np.isfinite(log_det(B[start])):
            continue
        chosen = start.copy()
        exchanges = _exchange(B, chosen, limit, tolerance)
        value = log_det(B[chosen])
        if value > best[0]:
            best = (value, chosen, exchanges)
    return PostureDesign(best[1], best[0], greedy, best[2])
