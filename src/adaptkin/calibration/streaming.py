r"""Streaming identification from a log: the one estimator, fed sample by sample.

:class:`LearningLawEstimator` evaluates the regressor at each logged configuration and hands
``(t, Y(q), x - c(q))`` to :class:`adaptkin.estimation.estimator.Estimator`, the estimator the
controller's step runs: window integrals (12)-(13), the outlier gate, the information sum (or the
paper's stack) with absolute points, update law (11) stepped implicitly and the projection. With
no controller in the loop the tracking term is zero, so the estimate follows the learning term
alone, ``phihat_dot = k_cl Gamma (b - S phihat)``, whose fixed point is the least-squares
estimate over the points in the information. No ``tau`` is needed, so the task need not be
square: any logged joints, any measured axes.
"""

from __future__ import annotations

import numpy as np

from adaptkin._kernels.state import WINDOW_ACCEPTED, WINDOW_NONE
from adaptkin.calibration.identify_settings import IdentifySettings
from adaptkin.estimation.estimator import Estimator
from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.robust import ResidualGate
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.batch_regressor import BatchRegressor
from adaptkin.model.regressor import KinematicRegressor

__all__ = ["LearningLawEstimator"]


class LearningLawEstimator:
    """The estimator over a log, one sample at a time (module docstring).

    Call :meth:`observe` once per sample. Missing measurements (NaN in ``x``) are skipped.

    Args:
        regressor: Regressor of the nominal robot, parameters and (possibly non-square) task.
        settings: Windows, information, gains and gate.
        phi_initial: Initial estimate (p,) [m]; default nominal.
    """

    def __init__(
        self,
        regressor: KinematicRegressor,
        settings: IdentifySettings | None = None,
        phi_initial: np.ndarray | None = None,
    ) -> None:
        self.regressor = regressor
        self.settings = settings or IdentifySettings()
        parameters = regressor.parameters
        initial = parameters.nominal if phi_initial is None else phi_initial
        self.estimator = Estimator(
            self.settings.estimator(),
            parameters.check(initial, "phi_initial"),
            regressor.task.dim,
            regressor.task.position_rows,
        )
        self._min_excitation = self.settings.min_excitation
        rows = np.asarray(regressor.task.rows)
        self._orientation_rows = np.flatnonzero(rows >= 3)
        self._last_t: float | None = None
        #: Every candidate window with motion: (t_end, W, X, accepted by the gate).
        self.candidates: list[tuple[float, np.ndarray, np.ndarray, bool]] = []
        #: After :meth:`observe_log`: the candidate windows as sample indices ``(end, start,
        #: accepted)`` (``W_i = Y[end] - Y[start]``, ``X_i = x_net[end] - x_net[start]``).
        self.window_rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def candidate_count(self) -> int:
        """Candidate windows (with motion) so far."""
        if self.window_rows is not None:
            return len(self.window_rows[0])
        return len(self.candidates)

    @property
    def phi_hat(self) -> np.ndarray:
        """The estimate (p,) [m] (a copy)."""
        return self.estimator.phi_hat

    @property
    def stack(self) -> HistoryStack | InformationSum:
        """The estimator's information (sum or stack)."""
        return self.estimator.information

    @property
    def gate(self) -> ResidualGate:
        """The estimator's outlier gate."""
        assert self.estimator.gate is not None  # IdentifySettings always has one
        return self.estimator.gate

    @property
    def last_t(self) -> float | None:
        """Time [s] of the last sample taken, None before the first."""
        return self._last_t

    def observe(self, t: float, q_full: np.ndarray, x: np.ndarray) -> None:
        """Take one sample: time [s], full configuration (nq,), measurement (m,) (NaN: missing).

        Raises:
            InvalidArgument: Non-finite or non-increasing time, wrong shapes, non-finite ``q``
                (the estimator is left as it was).
        """
        t = float(t)
        if not np.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        if self._last_t is not None and t <= self._last_t:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        q_full = self.regressor.robot.check_configuration(q_full, "q_full")
        x = np.asarray(x, dtype=float)
        if x.shape != (self.regressor.task.dim,):
            raise InvalidArgument(
                "x", f"expected {self.regressor.task.dim} values, got shape {x.shape}"
            )
        self._last_t = t
        if not np.all(np.isfinite(x)):
            return  # missing: the next measured sample steps the law over the whole interval
        kin = self.regressor.evaluate(q_full)
        x_net = x - kin.c
        x_net[self._orientation_rows] = 0.0  # Y and c are zero there: no information on phi
        self.estimator.observe(t, kin.Y, x_net)
        window = self.estimator.last_window
        if window is not None:
            status, W, X = window
            if np.linalg.norm(W) >= self._min_excitation:
                self.candidates.append((t, W, X, status == WINDOW_ACCEPTED))

    def observe_log(
        self, t: np.ndarray, x: np.ndarray, q_full: np.ndarray, history_points: int = 2_000
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Take a whole log at once: times (K,) [s] strictly increasing, measurements ``x``
        (K, m) (NaN rows: missing) and full configurations ``q_full`` (K, nq). The same
        estimate as :meth:`observe` sample by sample: ``Y`` and ``c`` come chunk by chunk from
        :class:`adaptkin.model.batch_regressor.BatchRegressor` (never all at once) and the
        estimator runs over each chunk in compiled blocks.

        Returns:
            ``(indices, phi, lambda_min)``: the estimate (H, p) [m] and ``lambda_min(S)`` (H,)
            after the samples ``indices`` (H,), at most ``history_points`` of them evenly spread
            (and the last).

        Raises:
            InvalidArgument: Shapes that differ, or samples already taken.
        """
        K = len(t)
        m, p = self.regressor.task.dim, len(self.regressor.parameters)
        if x.shape != (K, m) or len(q_full) != K:
            raise InvalidArgument("x", f"expected ({K}, {m}) measurements and {K} configurations")
        if self._last_t is not None:
            raise InvalidArgument("observe_log", "the estimator has taken samples already")
        t = np.ascontiguousarray(t, dtype=float)
        measured = np.all(np.isfinite(x), axis=1)
        status = np.zeros(K, dtype=np.int64)
        start_t = np.full(K, np.nan)
        norm = np.zeros(K)
        stride = max(1, -(-K // max(1, history_points)))
        ends = [*range(stride, K, stride), K] if K else []
        phi = np.empty((len(ends), p))
        lambdas = np.empty(len(ends))
        h = 0
        for rows, _, Y, c in BatchRegressor(self.regressor).chunks(q_full):
            net = np.where(measured[rows, None], x[rows] - c, 0.0)
            net[:, self._orientation_rows] = 0.0
            views = (status[rows], start_t[rows], norm[rows])
            first = rows.start
            while first < rows.stop:
                last = min(ends[h], rows.stop)
                self.estimator.observe_many(
                    t[rows], Y, net, measured[rows], first - rows.start, last - rows.start, views
                )
                if last == ends[h]:
                    phi[h], lambdas[h] = self.estimator.phi_hat, self.stack.lambda_min
                    h += 1
                first = last
        if K:
            self._last_t = float(t[-1])
        formed = np.flatnonzero((status != WINDOW_NONE) & (norm >= self._min_excitation))
        start = np.searchsorted(t, start_t[formed])
        self.window_rows = (formed, start, status[formed] == WINDOW_ACCEPTED)
        return np.array(ends, dtype=np.int64) - 1, phi, lambdas
