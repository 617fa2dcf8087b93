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

**Augmenting measured postures.** With ``given`` blocks (the postures already measured), every
``M`` above is ``M_0 + M(D)``, ``M_0 = sum_{k in given} B_k^T B_k``: the greedy start adds to
it, the exchange swaps only the new postures, and ``log det`` is that of the whole set. Then any
``N >= 1`` is admissible, as long as the whole set determines every combination.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.self_collision import SelfCollision
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "PostureDesign",
    "candidate_postures",
    "d_optimal_design",
    "fixed_information",
    "log_det",
    "mean_log_det",
]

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


def log_det(B: np.ndarray, fixed: np.ndarray | None = None) -> float:
    """``log det(M_0 + sum_k B_k^T B_k)`` for blocks (K, m, r), ``M_0`` = ``fixed`` (r, r)
    (default zero); ``-inf`` if singular."""
    M = np.einsum("kmi,kmj->ij", B, B)
    if fixed is not None:
        M = M + fixed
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


def _greedy(draws: list[np.ndarray], N: int, fixed: list[np.ndarray]) -> np.ndarray:
    """The greedy start on the mean over ``draws`` of ``log det`` (module docstring), from the
    draws' ``fixed`` information."""
    C = draws[0].shape[0]
    Ms = []
    for B, M0 in zip(draws, fixed, strict=True):
        r = B.shape[2]
        scale = float(np.einsum("kmi,kmi->", B, B)) / (C * r)
        Ms.append(M0 + 1e-6 * max(scale, 1e-300) * np.eye(r))
    chosen: list[int] = []
    available = np.ones(C, dtype=bool)
    for _ in range(N):
        gain = np.zeros(C)
        for B, M in zip(draws, Ms, strict=True):
            V = _gram(np.linalg.cholesky(M), B)
            G = np.einsum("cri,crj->cij", V, V) + np.eye(B.shape[1])
            gain += np.linalg.slogdet(G)[1] / len(draws)
        gain[~available] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        available[best] = False
        Ms = [M + B[best].T @ B[best] for B, M in zip(draws, Ms, strict=True)]
    return np.array(chosen, dtype=int)


def _swap_ratios(B: np.ndarray, chosen: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Determinant ratios (C, N) of every single exchange (candidate ``j``, position ``i`` in
    ``chosen``) with the ``fixed`` information (r, r) kept; ``-inf`` for candidates already
    chosen."""
    C, m, r = B.shape
    M = fixed + np.einsum("kmi,kmj->ij", B[chosen], B[chosen])
    V = _gram(np.linalg.cholesky(M), B)  # (C, r, m)
    Vs = V[chosen]  # (N, r, m)
    Gii = np.einsum("nri,nrj->nij", Vs, Vs) - np.eye(m)  # (N, m, m)
    ratios = np.empty((C, len(chosen)))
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
        ratios[start : start + c] = sign * np.linalg.det(block)
    ratios[chosen] = -np.inf
    return ratios


def _best_swap(
    draws: list[np.ndarray], chosen: np.ndarray, fixed: list[np.ndarray] | None = None
) -> tuple[float, int, int]:
    """``(gain, position in chosen, candidate)`` of the single exchange with the largest gain
    of the mean ``log det`` over ``draws`` (``(0, -1, -1)`` if none is admissible), the draws'
    ``fixed`` information kept (default none)."""
    fixed = fixed_information(None, draws) if fixed is None else fixed
    gain = np.zeros((draws[0].shape[0], len(chosen)))
    with np.errstate(divide="ignore", invalid="ignore"):
        for B, M0 in zip(draws, fixed, strict=True):
            ratios = _swap_ratios(B, chosen, M0)
            gain += np.where(ratios > 0, np.log(np.where(ratios > 0, ratios, 1.0)), -np.inf)
    gain /= len(draws)
    j, i = np.unravel_index(int(np.argmax(gain)), gain.shape)
    if not np.isfinite(gain[j, i]):
        return 0.0, -1, -1
    return float(gain[j, i]), int(i), int(j)


def _exchange(
    draws: list[np.ndarray], chosen: np.ndarray, limit: int, tolerance: float,
    fixed: list[np.ndarray],
) -> int:  # fmt: skip
    """Fedorov's exchange on ``chosen`` in place; returns the swaps made."""
    exchanges = 0
    while exchanges < limit:
        gain, i, j = _best_swap(draws, chosen, fixed)
        if i < 0 or gain <= np.log1p(tolerance):
            break
        chosen[i] = j
        exchanges += 1
    return exchanges


def mean_log_det(
    draws: Sequence[np.ndarray], chosen: np.ndarray, fixed: Sequence[np.ndarray] | None = None
) -> float:
    """``mean_d log det(M_0d + M_d(chosen))`` over the draws' blocks, ``M_0d`` their ``fixed``
    information (default none); ``-inf`` if any is singular."""
    zeros = [None] * len(draws) if fixed is None else list(fixed)
    return float(np.mean([log_det(B[chosen], M0) for B, M0 in zip(draws, zeros, strict=True)]))


def fixed_information(
    given: np.ndarray | Sequence[np.ndarray] | None, draws: Sequence[np.ndarray]
) -> list[np.ndarray]:
    """``M_0`` (r, r) per draw of the ``given`` blocks (K0, m, r) (one array, or one per draw,
    as ``draws``); zeros without.

    Raises:
        InvalidArgument: ``given`` not matching the draws (their number, rows or columns).
    """
    if given is None:
        return [np.zeros((B.shape[2], B.shape[2])) for B in draws]
    blocks = [np.asarray(given, dtype=float)] if isinstance(given, np.ndarray) else [
        np.asarray(g, dtype=float) for g in given
    ]  # fmt: skip
    if len(blocks) != len(draws) or any(
        g.ndim != 3 or g.shape[1:] != B.shape[1:] for g, B in zip(blocks, draws, strict=True)
    ):
        raise InvalidArgument(
            "given", f"need blocks (K0, m, r) like the candidates' {[B.shape[1:] for B in draws]}"
            f", one per draw; got {[g.shape for g in blocks]}"
        )  # fmt: skip
    return [np.einsum("kmi,kmj->ij", g, g) for g in blocks]


def _as_draws(B: np.ndarray | Sequence[np.ndarray]) -> list[np.ndarray]:
    draws = [np.asarray(B, dtype=float)] if isinstance(B, np.ndarray) else [
        np.asarray(b, dtype=float) for b in B
    ]  # fmt: skip
    if not draws or any(b.ndim != 3 for b in draws):
        raise InvalidArgument("B", "need blocks (C, m, r), or a non-empty list of them (draws)")
    C, m = draws[0].shape[:2]
    if any(b.shape[:2] != (C, m) for b in draws):
        raise InvalidArgument(
            "B", f"every draw needs the same candidates and rows, got "
            f"{sorted({b.shape[:2] for b in draws})}"
        )  # fmt: skip
    return draws


def d_optimal_design(
    B: np.ndarray | Sequence[np.ndarray],
    N: int,
    max_exchanges: int | None = None,
    tolerance: float = 1e-9,
    restarts: int = 4,
    seed: int = 0,
    given: np.ndarray | Sequence[np.ndarray] | None = None,
) -> PostureDesign:
    """Choose ``N`` of the candidates' whitened blocks ``B`` (C, m, r) by D-optimality.

    The greedy start and ``restarts`` seeded random starts (those that determine every
    combination) are each improved by the exchange; the best result is returned. ``B`` may be a
    list of blocks, one per draw of the geometry (the pseudo-Bayesian criterion, module
    docstring, :mod:`adaptkin.calibration.posture_prior`): the same candidates and rows, each
    with its own identified combinations; the criterion is then the mean ``log det`` over the
    draws, and one draw is the plain criterion.

    Args:
        B: :func:`adaptkin.calibration.information.information_blocks` of the candidates, or
            a list of them.
        N: Postures to choose, ``ceil(r / m) <= N <= C`` (``r`` the largest over draws).
        max_exchanges: Upper bound on exchanges per start (default ``10 N``).
        tolerance: Smallest relative increase of ``det M`` (of the geometric mean over the
            draws) an exchange must bring.
        restarts: Random starts besides the greedy one.
        seed: Seed of the random starts.
        given: Blocks (K0, m, r) of postures already measured (one per draw with draws), which
            every design keeps (module docstring, "Augmenting measured postures"); ``log_det``
            is then that of the whole set.

    Raises:
        InvalidArgument: ``N`` out of range; draws of different candidates or rows; ``given``
            not like the candidates.
        NotIdentifiable: No ``N`` candidates (with ``given``) determine every combination.
    """
    draws = _as_draws(B)
    fixed = fixed_information(given, draws)
    C, m = draws[0].shape[:2]
    r = max(b.shape[2] for b in draws)
    needed = -(-r // m) if given is None else 1
    if not needed <= int(N) <= C:
        raise InvalidArgument(
            "N", f"{r} combinations measured {m} rows at a time need {needed} to {C} postures "
            f"(the candidates), got {N}"
        )  # fmt: skip
    greedy_start = _greedy(draws, int(N), fixed)
    greedy = mean_log_det(draws, greedy_start, fixed)
    if not np.isfinite(greedy):
        raise NotIdentifiable(
            f"no {N} of the {C} candidates determine the {r} combinations"
            + ("" if given is None else " with the given postures"),
            [],
            hint="draw more candidates, or measure more postures",
        )
    limit = 10 * int(N) if max_exchanges is None else int(max_exchanges)
    rng = np.random.default_rng(seed)
    starts = [greedy_start] + [rng.choice(C, int(N), replace=False) for _ in range(restarts)]
    best: tuple[float, np.ndarray, int] = (-np.inf, greedy_start, 0)
    for start in starts:
        if not np.isfinite(mean_log_det(draws, start, fixed)):
            continue
        chosen = start.copy()
        exchanges = _exchange(draws, chosen, limit, tolerance, fixed)
        value = mean_log_det(draws, chosen, fixed)
        if value > best[0]:
            best = (value, chosen, exchanges)
    return PostureDesign(best[1], best[0], greedy, best[2])
