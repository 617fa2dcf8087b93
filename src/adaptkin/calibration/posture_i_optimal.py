r"""I-optimal refinement of a posture design: the postures that minimise the predicted held-out
error itself, not the volume of the combinations' confidence ellipsoid.

The least-squares covariance of the identified combinations from a design ``D`` is
``P = M(D)^{-1}``, ``M(D) = sum_{k in D} B_k^T B_k`` (whitened blocks,
:func:`adaptkin.calibration.information.information_blocks`), and the predicted mean squared
held-out position error over configurations ``h`` is

.. math::  e^2 = \operatorname{mean}_h \operatorname{tr}(J_h P J_h^T) = \operatorname{tr}(W P),
    \qquad W = \operatorname{mean}_h J_h^T J_h

(:func:`adaptkin.calibration.information.held_out_error`). I-optimality (also called
V-optimality or integrated variance; Atkinson, Donev & Tobias 2007, *Optimum Experimental
Designs, with SAS*, ch. 10-11; Box & Draper 1959) minimises ``tr(W P)``. ``W`` is taken over the
*candidates* (uniform draws within the joint limits, as the held-out set but not it), so the
design is not fitted to the configurations it is scored on.

**Optimiser** (:func:`i_optimal_exchange`): Fedorov's exchange on ``tr(W P)``. Swapping chosen
posture ``i`` for candidate ``j`` changes ``M`` by ``U S U^T`` with ``U = [B_j^T, B_i^T]``,
``S = diag(I, -I)``; by the Woodbury identity, with ``M = L L^T``, ``V_c = L^{-1} B_c^T``,
``G_ab = V_a^T V_b`` and ``H_ab = V_a^T (L^{-1} W L^{-T}) V_b``,

.. math::  \operatorname{tr}(W P') = \operatorname{tr}(W P) - \operatorname{tr}(C^{-1} H_U),
    \quad C = \begin{bmatrix} I + G_{jj} & G_{ji} \\ G_{ij} & G_{ii} - I \end{bmatrix},
    \quad H_U = \begin{bmatrix} H_{jj} & H_{ji} \\ H_{ij} & H_{ii} \end{bmatrix}

(``(-1)^m det C`` is the determinant ratio of the swap, :mod:`adaptkin.calibration.
posture_design`; swaps that would make ``M`` singular are skipped). The best swap is made while
it lowers ``tr(W P)`` by more than ``tolerance`` (relative), at most ``max_exchanges`` times.
Started from the D-optimal design (and others), it returns a local optimum no worse than its
start. With postures already measured (``given``), ``M`` is ``M_0 + M(D)`` throughout, as in
:mod:`adaptkin.calibration.posture_design`: only the new postures are swapped.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.posture_design import (
    PostureDesign,
    d_optimal_design,
    fixed_information,
    log_det,
)
from adaptkin.exceptions import InvalidArgument

__all__ = ["held_out_weight", "i_optimal_design", "i_optimal_exchange", "i_value"]

#: Candidates evaluated at once (memory: chunk * N * (2m)^2 floats, twice).
_CHUNK = 256
#: Smallest determinant ratio of an admissible swap (below it ``M`` would be near singular).
_MIN_RATIO = 1e-8


def i_value(B: np.ndarray, W: np.ndarray, fixed: np.ndarray | None = None) -> float:
    """``tr(W M^{-1})`` of blocks ``B`` (K, m, r), ``M = M_0 + sum_k B_k^T B_k`` with
    ``M_0`` = ``fixed`` (default zero); ``inf`` if ``M`` is singular."""
    M = np.einsum("kmi,kmj->ij", B, B)
    if fixed is not None:
        M = M + fixed
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return float("inf")
    X = np.linalg.solve(L, np.linalg.cholesky(W + 1e-300 * np.eye(len(W))))
    return float(np.sum(X**2))


def _best_swap(
    B: np.ndarray, W: np.ndarray, chosen: np.ndarray, fixed: np.ndarray | None = None
) -> tuple[float, int, int]:
    """``(decrease of tr(W P), position in chosen, candidate)`` of the best single exchange,
    the ``fixed`` information (r, r) kept (default none)."""
    from scipy.linalg import solve_triangular

    C, m, r = B.shape
    M = np.einsum("kmi,kmj->ij", B[chosen], B[chosen])
    if fixed is not None:
        M = M + fixed
    L = np.linalg.cholesky(M)
    V = solve_triangular(L, B.reshape(C * m, r).T, lower=True).T.reshape(C, m, r)  # V_c^T
    Wt = solve_triangular(L, solve_triangular(L, W, lower=True).T, lower=True)  # L^-1 W L^-T
    VW = V @ Wt  # (C, m, r): V_c^T Wt
    Vs, VWs = V[chosen], VW[chosen]
    Gii = np.einsum("nir,njr->nij", Vs, Vs) - np.eye(m)
    Hii = np.einsum("nir,njr->nij", VWs, Vs)
    outside = np.ones(C, dtype=bool)
    outside[chosen] = False
    sign = (-1.0) ** m
    best = (0.0, -1, -1)
    for start in range(0, C, _CHUNK):
        Vj, VWj = V[start : start + _CHUNK], VW[start : start + _CHUNK]
        c, n = Vj.shape[0], len(chosen)
        cap = np.empty((c, n, 2 * m, 2 * m))
        cap[:, :, :m, :m] = (np.einsum("cir,cjr->cij", Vj, Vj) + np.eye(m))[:, None]
        Gji = np.einsum("cir,njr->cnij", Vj, Vs)
        cap[:, :, :m, m:] = Gji
        cap[:, :, m:, :m] = Gji.transpose(0, 1, 3, 2)
        cap[:, :, m:, m:] = Gii[None]
        H = np.empty_like(cap)
        H[:, :, :m, :m] = np.einsum("cir,cjr->cij", VWj, Vj)[:, None]
        Hji = np.einsum("cir,njr->cnij", VWj, Vs)
        H[:, :, :m, m:] = Hji
        H[:, :, m:, :m] = Hji.transpose(0, 1, 3, 2)
        H[:, :, m:, m:] = Hii[None]
        admissible = (sign * np.linalg.det(cap) > _MIN_RATIO) & outside[start : start + c, None]
        cap[~admissible] = np.eye(2 * m)
        decrease = np.trace(np.linalg.solve(cap, H), axis1=-2, axis2=-1)
        decrease[~admissible] = -np.inf
        j, i = np.unravel_index(int(np.argmax(decrease)), decrease.shape)
        if decrease[j, i] > best[0]:
            best = (float(decrease[j, i]), int(i), start + int(j))
    return best


def i_optimal_exchange(
    B: np.ndarray,
    W: np.ndarray,
    start: np.ndarray,
    max_exchanges: int | None = None,
    tolerance: float = 1e-9,
    given: np.ndarray | None = None,
) -> tuple[np.ndarray, float, int]:
    """Fedorov's exchange on ``tr(W M^{-1})`` from the design ``start`` (module docstring).

    Args:
        B: Whitened blocks of the candidates (C, m, r).
        W: Weight (r, r), symmetric positive semi-definite: the mean ``J^T J`` of the position
            rows of the identified columns (unwhitened) over configurations like the held-out
            ones.
        start: Indices (N,) of a design that determines every combination.
        max_exchanges: Upper bound on swaps (default ``10 N``).
        tolerance: Smallest relative decrease a swap must bring.
        given: Blocks (K0, m, r) of postures already measured, kept in every design.

    Returns:
        ``(indices (N,), tr(W M^{-1}), swaps made)``.

    Raises:
        InvalidArgument: ``W`` of the wrong shape, or ``start`` singular.
    """
    C, m, r = B.shape
    W = np.asarray(W, dtype=float)
    if W.shape != (r, r):
        raise InvalidArgument("W", f"must be ({r}, {r}) for {r} combinations, got {W.shape}")
    (fixed,) = fixed_information(given, [B])
    chosen = np.array(start, dtype=int).copy()
    value = i_value(B[chosen], W, fixed)
    if not np.isfinite(value):
        raise InvalidArgument("start", "the start design leaves a combination undetermined")
    limit = 10 * len(chosen) if max_exchanges is None else int(max_exchanges)
    swaps = 0
    while swaps < limit:
        decrease, i, j = _best_swap(B, W, chosen, fixed)
        if i < 0 or decrease <= tolerance * value:
            break
        chosen[i] = j
        value = i_value(B[chosen], W, fixed)
        swaps += 1
    return chosen, value, swaps


def i_optimal_design(
    B: np.ndarray,
    W: np.ndarray,
    N: int,
    restarts: int = 4,
    seed: int = 0,
    given: np.ndarray | None = None,
) -> PostureDesign:
    """``N`` postures by I-optimality: the D-optimal design
    (:func:`adaptkin.calibration.posture_design.d_optimal_design`, with its ``restarts``) and
    ``restarts`` seeded random starts, each refined by :func:`i_optimal_exchange`; the design
    with the smallest ``tr(W M^{-1})`` is returned (``log_det`` and ``exchanges`` are its own;
    ``greedy_log_det`` that of the D-optimal design's greedy start). ``given``: blocks of
    postures already measured, kept in every design (``log_det`` then of the whole set).

    Raises:
        InvalidArgument: ``N`` out of range, ``W`` of the wrong shape.
        NotIdentifiable: No ``N`` candidates determine every combination.
    """
    d_design = d_optimal_design(B, N, restarts=restarts, seed=seed, given=given)
    (fixed,) = fixed_information(given, [B])
    rng = np.random.default_rng(seed + 1)
    starts = [d_design.indices] + [
        rng.choice(B.shape[0], int(N), replace=False) for _ in range(restarts)
    ]
    best: tuple[float, np.ndarray, int] = (np.inf, d_design.indices, 0)
    for start in starts:
        if not np.isfinite(i_value(B[start], W, fixed)):
            continue
        chosen, value, swaps = i_optimal_exchange(B, W, start, given=given)
        if value < best[0]:
            best = (value, chosen, swaps)
    return PostureDesign(best[1], log_det(B[best[1]], fixed), d_design.greedy_log_det, best[2])


def held_out_weight(A: np.ndarray, columns: np.ndarray, orientation_rows: int = 0) -> np.ndarray:
    """``W = mean_k J_k^T J_k`` (r, r) of the position rows of Jacobians ``A`` (K, m, p)
    (position rows first, the last ``orientation_rows`` are orientations) on ``columns``:
    the I-optimal weight over configurations ``A`` was evaluated at [m^2/unit^2]."""
    J = A[:, : A.shape[1] - orientation_rows][:, :, np.asarray(columns, dtype=int)]
    return np.einsum("kmi,kmj->ij", J, J) / J.shape[0]
