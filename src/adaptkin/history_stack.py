r"""History stack of window-integrated data, filled by singular-value maximisation.

Each point ``i`` holds the window integrals of eqs. (12)-(13) of the paper,
``X_i`` (m,) [m] and ``W_i`` (m, p) [m/m], with ``X_i = W_i phi`` for the true ``phi``. The stack
keeps the information matrix and vector

.. math::  S = \sum_i W_i^T W_i, \qquad b = \sum_i W_i^T X_i

used by the update law. Recording rule (Chowdhary & Johnson, ACC 2011): while not full, add
every point whose ``||W_i||_F`` is at least ``min_excitation``; when full, try the new point in
each slot and keep the swap that most increases ``lambda_min(S)``, only if it increases it. So
``lambda_min(S)`` never decreases.
"""

from __future__ import annotations

import numpy as np

from .exceptions import InvalidArgument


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
        self.lambda_min = float(np.linalg.eigvalsh(self.S)[0])

    def consider(self, W: np.ndarray, X: np.ndarray, t: float = np.nan) -> bool:
        """Offer a new point; return whether it was stored.

        Args:
            W: Window-integrated regressor (m, p).
            X: Window-integrated task displacement (m,), net of terms not in ``phi``.
            t: Time of the window's end [s] (kept for inspection).
        """
        if np.linalg.norm(W) < self.min_excitation:
            return False
        if not self.full:
            self._store(self.count, W, X, t)
            self.count += 1
            self._refresh()
            return True
        gram = W.T @ W
        candidates = self.S[None, :, :] - self._gram + gram[None, :, :]
        scores = np.linalg.eigvalsh(candidates)[:, 0]
        best = int(np.argmax(scores))
        if scores[best] <= self.lambda_min * (1.0 + 1e-12):
            return False
        self._store(best, W, X, t)
        self._refresh()
        return True

    def copy(self) -> HistoryStack:
        """An independent copy (arrays copied)."""
        twin = HistoryStack(self.capacity, self.n_params, self.dim, self.min_excitation)
        for name in ("W", "X", "times", "_gram", "_moment", "S", "b"):
            setattr(twin, name, getattr(self, name).copy())
        twin.count = self.count
        twin.lambda_min = self.lambda_min
        return twin
