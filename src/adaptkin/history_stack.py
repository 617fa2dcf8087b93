r"""History stack of window-integrated data, filled by singular-value maximisation.

Each point ``i`` holds the window integrals of eqs. (12)-(13) of the paper,
``X_i`` (m,) [m] and ``W_i`` (m, p) [m/m], with ``X_i = W_i phi`` for the true ``phi``. The stack
keeps the information matrix and vector

.. math::  S = \sum_i W_i^T W_i, \qquad b = \sum_i W_i^T X_i

used by the update law. Recording rule (Chowdhary & Johnson, ACC 2011): while not full, add
every point whose ``||W_i||_F`` is at least ``min_excitation``; when full, try the new point in
each slot and keep the swap that most increases ``lambda_min(S)``, only if it increases it. So
``lambda_min(S)`` never decreases.

Scoring is pruned without changing the choice (up to rounding of the eigenvalues). With ``v``
the unit eigenvector of ``S`` for ``lambda_min`` (kept from the last refresh), the Rayleigh
quotient bounds every candidate,

.. math::  \lambda_{min}(S - W_j^T W_j + W^T W) \le \lambda_{min}(S) + |W v|^2 - |W_j v|^2
    =: \beta_j ,

so slots with ``beta_j <= lambda_min(S)`` cannot gain. The others are taken in decreasing order
of ``beta_j`` until the best score so far reaches the next bound; a Cholesky factorisation of
``S_j - best I`` (about 1 us) tells whether slot ``j`` beats the best so far, and only then is
its smallest eigenvalue computed (LAPACK ``dsyevr`` for the smallest eigenpair only).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dsyevr

from .exceptions import InvalidArgument


def smallest_eigenvalue(A: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetric matrix ``A`` (LAPACK ``dsyevr``, that one only)."""
    w, _, _, _, info = dsyevr(A, compute_v=0, range="I", il=1, iu=1)
    if info != 0:  # pragma: no cover - LAPACK failure: fall back to the full solver
        return float(np.linalg.eigvalsh(A)[0])
    return float(w[0])


def _smallest_eigenpair(A: np.ndarray) -> tuple[float, np.ndarray]:
    w, z, _, _, info = dsyevr(A, compute_v=1, range="I", il=1, iu=1)
    if info != 0:  # pragma: no cover
        values, vectors = np.linalg.eigh(A)
        return float(values[0]), vectors[:, 0]
    return float(w[0]), z[:, 0]


class HistoryStack:
    """A fixed-capacity stack of (``W_i``, ``X_i``) points.

    Args:
        capacity: Number of points N (paper: 20).
        n_params: Number of parameters p.
        dim: Rows m of each point.
        min_excitation: Smallest ``||W_i||_F`` worth recording [m/m].
    """

    def __init__(
        self, capacity: int, n_params: int, dim: int, min_excitation: float = 1e-3
    ) -> None:
        if capacity < 1:
            raise InvalidArgument("capacity", f"must be at least 1, got {capacity}")
        if n_params < 1 or dim < 1:
            raise InvalidArgument(
                "n_params", f"need at least one parameter and one row, got p={n_params}, m={dim}"
            )
        self.capacity = int(capacity)
        self.n_params = int(n_params)
        self.dim = int(dim)
        self.min_excitation = float(min_excitation)
        self.W = np.zeros((capacity, dim, n_params))
        self.X = np.zeros((capacity, dim))
        self.times = np.full(capacity, np.nan)
        self._gram = np.zeros((capacity, n_params, n_params))
        self._moment = np.zeros((capacity, n_params))
        self.count = 0
        self.S = np.zeros((n_params, n_params))
        self.b = np.zeros(n_params)
        self.lambda_min = 0.0
        self._v = np.zeros(n_params)  # unit eigenvector of S for lambda_min
        self._wv2 = np.zeros(capacity)  # |W_j v|^2 of each slot
        self._eye = np.eye(n_params)
        self._min_excitation2 = self.min_excitation**2

    def __len__(self) -> int:
        return self.count

    @property
    def full(self) -> bool:
        """Whether all N slots hold a point."""
        return self.count == self.capacity

    def _store(self, slot: int, W: np.ndarray, X: np.ndarray, t: float) -> None:
        self.W[slot] = W
        self.X[slot] = X
        self.times[slot] = t
        self._gram[slot] = W.T @ W
        self._moment[slot] = W.T @ X

    def _refresh(self) -> None:
        """Recompute S, b and lambda_min from the stored points (no drift from updates)."""
        self.S = self._gram[: self.count].sum(axis=0)
        self.b = self._moment[: self.count].sum(axis=0)
        self.lambda_min, self._v = _smallest_eigenpair(self.S)
        Wv = self.W @ self._v  # (N, m)
        self._wv2 = np.einsum("ij,ij->i", Wv, Wv)

    def consider(self, W: np.ndarray, X: np.ndarray, t: float = np.nan) -> bool:
        """Offer a new point; return whether it was stored.

        Args:
            W: Window-integrated regressor (m, p).
            X: Window-integrated task displacement (m,), net of terms not in ``phi``.
            t: Time of the window's end [s] (kept for inspection).
        """
        flat = W.ravel()
        if flat @ flat < self._min_excitation2:  # ||W||_F < min_excitation
            return False
        if not self.full:
            self._store(self.count, W, X, t)
            self.count += 1
            self._refresh()
            return True
        Wv = W @ self._v
        bounds = (Wv @ Wv) - self._wv2  # beta_j - lambda_min
        order = np.argsort(-bounds)
        threshold = self.lambda_min * (1.0 + 1e-12)
        gain_needed = threshold - self.lambda_min
        if bounds[order[0]] <= gain_needed:
            return False
        base = self.S + W.T @ W
        best, best_score = -1, threshold
        shifted = base - best_score * self._eye  # S_j - best I = shifted - W_j^T W_j
        for slot in order:
            if bounds[slot] <= best_score - self.lambda_min:
                break  # no later slot can beat best_score
            if dpotrf(shifted - self._gram[slot], 1, 0)[1] != 0:
                continue  # no Cholesky factor: lambda_min(S_j) <= best_score
            score = smallest_eigenvalue(base - self._gram[slot])
            if score > best_score:
                best, best_score = int(slot), score
                shifted = base - best_score * self._eye
        if best < 0:
            return False
        self._store(best, W, X, t)
        self._refresh()
        return True

    def copy(self) -> HistoryStack:
        """An independent copy (arrays copied)."""
        twin = HistoryStack(self.capacity, self.n_params, self.dim, self.min_excitation)
        for name in ("W", "X", "times", "_gram", "_moment", "S", "b", "_v", "_wv2"):
            setattr(twin, name, getattr(self, name).copy())
        twin.count = self.count
        twin.lambda_min = self.lambda_min
        return twin


class InformationSum:
    r"""All offered points summed, none forgotten: the information of recursive least squares.

    The alternative to :class:`HistoryStack` selected by ``ControllerSettings(information="sum")``:
    every point with ``||W_i||_F >= min_excitation`` is added,

    .. math::  S = \sum_{i \le k} W_i^T W_i, \qquad b = \sum_{i \le k} W_i^T X_i ,

    so the fixed point of the learning term, ``S^{-1} b``, is the least-squares estimate over
    *all* data so far (with Gaussian noise on absolute points, the batch solution), where the
    stack's is the least-squares estimate over its N points. ``lambda_min(S)`` never decreases
    (each point adds a positive semi-definite term). Sums of many points round; with ``1e6``
    points of unit size the relative error of ``S`` stays near ``1e-10``.

    Args:
        n_params: Number of parameters p.
        dim: Rows m of each point.
        min_excitation: Smallest ``||W_i||_F`` worth recording [m/m].
    """

    def __init__(self, n_params: int, dim: int, min_excitation: float = 1e-3) -> None:
        self.n_params = int(n_params)
        self.dim = int(dim)
        self.min_excitation = float(min_excitation)
        self.count = 0
        self.S = np.zeros((n_params, n_params))
        self.b = np.zeros(n_params)
        self._lambda_min: float | None = 0.0
        self._min_excitation2 = self.min_excitation**2

    def __len__(self) -> int:
        return self.count

    @property
    def full(self) -> bool:
        """Never: every point is kept."""
        return False

    @property
    def lambda_min(self) -> float:
        """Smallest eigenvalue of ``S`` (computed when read after a change)."""
        if self._lambda_min is None:
            self._lambda_min = smallest_eigenvalue(self.S) if self.n_params else 0.0
        return self._lambda_min

    def consider(self, W: np.ndarray, X: np.ndarray, t: float = np.nan) -> bool:
        """Add a point (unless ``||W||_F < min_excitation``); return whether it was added.

        ``S`` and ``b`` are replaced by new arrays, so holders of the old ones see no change.
        """
        flat = W.ravel()
        if flat @ flat < self._min_excitation2:
            return False
        self.S = self.S + W.T @ W
        self.b = self.b + W.T @ X
        self.count += 1
        self._lambda_min = None
        return True

    def restore(self, S: np.ndarray, b: np.ndarray, count: int) -> None:
        """Set the sums (from a saved state)."""
        self.S = np.array(S, dtype=float).reshape(self.n_params, self.n_params)
        self.b = np.array(b, dtype=float).reshape(self.n_params)
        self.count = int(count)
        self._lambda_min = None

    def copy(self) -> InformationSum:
        """An independent copy."""
        twin = InformationSum(self.n_params, self.dim, self.min_excitation)
        twin.restore(self.S, self.b, self.count)
        return twin
