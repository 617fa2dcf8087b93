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
a unit vector kept from the last change (the eigenvector of ``lambda_min``, by inverse
iteration) and ``rho = v^T S v`` its Rayleigh quotient (``= lambda_min`` for the eigenvector),
every candidate is bounded,

.. math::  \lambda_{min}(S - W_j^T W_j + W^T W) \le \rho + |W v|^2 - |W_j v|^2 =: \beta_j ,

so slots with ``beta_j <= lambda_min(S)`` cannot gain. The others are taken in decreasing order
of ``beta_j`` until the best score so far reaches the next bound; a Cholesky factorisation of
``S_j - best I`` tells whether slot ``j`` beats the best so far, and only then is its smallest
eigenvalue computed. The rule runs compiled (:mod:`adaptkin._kernels.information`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.linalg.lapack import dsyevr

from adaptkin._kernels.information import stack_consider, stack_restore, sum_consider
from adaptkin.exceptions import InvalidArgument


def smallest_eigenvalue(A: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetric matrix ``A`` (LAPACK ``dsyevr``, that one only)."""
    w, _, _, _, info = dsyevr(A, compute_v=0, range="I", il=1, iu=1)
    if info != 0:  # pragma: no cover - LAPACK failure: fall back to the full solver
        return float(np.linalg.eigvalsh(A)[0])
    return float(w[0])


def _rows(rows: np.ndarray | None, dim: int) -> np.ndarray:
    """The rows a stack's kernels use (int64), all of them by default."""
    if rows is None:
        return np.arange(dim, dtype=np.int64)
    rows = np.asarray(rows, dtype=np.int64)
    if rows.ndim != 1 or np.any(rows < 0) or np.any(rows >= dim):
        raise InvalidArgument("rows", f"must be indices below {dim}, got {rows}")
    return rows


class HistoryStack:
    """A fixed-capacity stack of (``W_i``, ``X_i``) points.

    The arrays live in numpy (``W``, ``X``, ``times``, ``S``, ``b``, ...) and the recording rule
    runs compiled (:func:`adaptkin._kernels.information.stack_consider`), the same kernel the
    estimator's step calls on its state.

    Args:
        capacity: Number of points N (paper: 20).
        n_params: Number of parameters p.
        dim: Rows m of each point.
        min_excitation: Smallest ``||W_i||_F`` worth recording [m/m].
        arrays: Storage to use instead of new arrays (views of a controller's buffer), by name:
            ``W, X, times, gram, moment, S, b, v, wv2, sf, si, work``.
        rows: The rows of the points that can be non-zero (default all; a pose task's
            orientation rows are always zero).
    """

    def __init__(
        self,
        capacity: int,
        n_params: int,
        dim: int,
        min_excitation: float = 1e-3,
        arrays: Mapping[str, np.ndarray] | None = None,
        rows: np.ndarray | None = None,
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
        N, p, m = self.capacity, self.n_params, self.dim
        if arrays is None:
            arrays = {
                "W": np.zeros((N, m, p)),
                "X": np.zeros((N, m)),
                "times": np.full(N, np.nan),
                "gram": np.zeros((N, p, p)),
                "moment": np.zeros((N, p)),
                "S": np.zeros((p, p)),
                "b": np.zeros(p),
                "v": np.zeros(p),
                "wv2": np.zeros(N),
                "sf": np.zeros(2),
                "si": np.zeros(2, dtype=np.int64),
                "work": np.zeros(3 * p * p + 3 * N + 8),
            }
        else:
            arrays["times"][:] = np.nan
        #: Stored points: ``W`` (N, m, p) [m/m], ``X`` (N, m) [m], ``times`` (N,) [s].
        self.W, self.X, self.times = arrays["W"], arrays["X"], arrays["times"]
        #: Information matrix ``S`` (p, p) and vector ``b`` (p,), updated in place.
        self.S, self.b = arrays["S"], arrays["b"]
        self._gram, self._moment = arrays["gram"], arrays["moment"]
        self._v, self._wv2 = arrays["v"], arrays["wv2"]  # unit vector for bounds, |W_j v|^2
        self._sf, self._si, self._work = arrays["sf"], arrays["si"], arrays["work"]
        self._rows = _rows(rows, m)
        self._min_excitation2 = self.min_excitation**2

    def __len__(self) -> int:
        return self.count

    @property
    def count(self) -> int:
        """Points stored."""
        return int(self._si[0])

    @property
    def version(self) -> int:
        """Incremented whenever ``S`` and ``b`` change (the update law's cache key)."""
        return int(self._si[1])

    @property
    def lambda_min(self) -> float:
        """Smallest eigenvalue of ``S``."""
        return float(self._sf[0])

    @property
    def full(self) -> bool:
        """Whether all N slots hold a point."""
        return self.count == self.capacity

    def consider(self, W: np.ndarray, X: np.ndarray, t: float = np.nan) -> bool:
        """Offer a new point; return whether it was stored.

        Args:
            W: Window-integrated regressor (m, p).
            X: Window-integrated task displacement (m,), net of terms not in ``phi``.
            t: Time of the window's end [s] (kept for inspection).
        """
        W = np.ascontiguousarray(W, dtype=float).reshape(self.dim, self.n_params)
        X = np.ascontiguousarray(X, dtype=float).reshape(self.dim)
        return bool(
            stack_consider(
                self.W, self.X, self.times, self._gram, self._moment, self.S, self.b, self._v,
                self._wv2, self._sf, self._si, W, X, float(t), self._min_excitation2, self._work,
                self._rows,
            )
        )  # fmt: skip

    def restore(self, W: np.ndarray, X: np.ndarray, times: np.ndarray, count: int) -> None:
        """Set the stored points (from a saved state) and recompute ``S``, ``b``,
        ``lambda_min``."""
        self.W[:] = W
        self.X[:] = X
        self.times[:] = times
        stack_restore(
            self.W, self.X, self.times, self._gram, self._moment, self.S, self.b, self._v,
            self._wv2, self._sf, self._si, int(count), self._rows,
        )  # fmt: skip

    def copy(self) -> HistoryStack:
        """An independent copy (arrays copied)."""
        twin = HistoryStack(
            self.capacity, self.n_params, self.dim, self.min_excitation, rows=self._rows
        )
        for name in ("W", "X", "times", "_gram", "_moment", "S", "b", "_v", "_wv2", "_sf", "_si"):
            getattr(twin, name)[...] = getattr(self, name)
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
        arrays: Storage to use instead of new arrays, by name: ``S, b, sf, si``.
        rows: The rows of the points that can be non-zero (default all).
    """

    def __init__(
        self,
        n_params: int,
        dim: int,
        min_excitation: float = 1e-3,
        arrays: Mapping[str, np.ndarray] | None = None,
        rows: np.ndarray | None = None,
    ) -> None:
        self.n_params = int(n_params)
        self.dim = int(dim)
        self.min_excitation = float(min_excitation)
        p = self.n_params
        if arrays is None:
            arrays = {
                "S": np.zeros((p, p)),
                "b": np.zeros(p),
                "sf": np.zeros(2),
                "si": np.zeros(2, dtype=np.int64),
            }
        #: Information matrix ``S`` (p, p) and vector ``b`` (p,), updated in place.
        self.S, self.b = arrays["S"], arrays["b"]
        self._sf, self._si = arrays["sf"], arrays["si"]
        self._lambda_version = 0  # version of S at which _sf[0] was computed
        self._rows = _rows(rows, self.dim)
        self._min_excitation2 = self.min_excitation**2

    def __len__(self) -> int:
        return self.count

    @property
    def count(self) -> int:
        """Points summed."""
        return int(self._si[0])

    @property
    def version(self) -> int:
        """Incremented whenever ``S`` and ``b`` change."""
        return int(self._si[1])

    @property
    def full(self) -> bool:
        """Never: every point is kept."""
        return False

    @property
    def lambda_min(self) -> float:
        """Smallest eigenvalue of ``S`` (computed when read after a change)."""
        if self._lambda_version != self.version:
            self._sf[0] = smallest_eigenvalue(self.S)
            self._lambda_version = self.version
        return float(self._sf[0])

    def consider(self, W: np.ndarray, X: np.ndarray, t: float = np.nan) -> bool:
        """Add a point (unless ``||W||_F < min_excitation``); return whether it was added."""
        W = np.ascontiguousarray(W, dtype=float).reshape(self.dim, self.n_params)
        X = np.ascontiguousarray(X, dtype=float).reshape(self.dim)
        return bool(sum_consider(self.S, self.b, self._si, W, X, self._min_excitation2, self._rows))

    def restore(self, S: np.ndarray, b: np.ndarray, count: int) -> None:
        """Set the sums (from a saved state)."""
        self.S[:] = np.asarray(S, dtype=float).reshape(self.n_params, self.n_params)
        self.b[:] = np.asarray(b, dtype=float).reshape(self.n_params)
        self._si[0] = int(count)
        self._si[1] += 1

    def copy(self) -> InformationSum:
        """An independent copy."""
        twin = InformationSum(self.n_params, self.dim, self.min_excitation, rows=self._rows)
        twin.restore(self.S, self.b, self.count)
        return twin
