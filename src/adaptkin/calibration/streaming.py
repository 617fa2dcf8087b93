r"""Streaming identification from a log: the learning law of the paper without a controller.

:class:`LearningLawEstimator` takes one sample at a time, ``(t, q, x)``. Windows
``W_i = Y(q(t_i)) - Y(q(t_i - dt_w))``, ``X_i = (x - c)(t_i) - (x - c)(t_i - dt_w)`` (eqs.
(12)-(13), positions only, so ``X_i = W_i phi`` exactly up to noise) [m] are screened by
:class:`~adaptkin.estimation.robust.ResidualGate` and offered to the information sum
(:class:`~adaptkin.estimation.history_stack.InformationSum`, default) or the paper's history stack
(:class:`~adaptkin.estimation.history_stack.HistoryStack`). Between samples the learning law
``phihat_dot = k_cl Gamma sum_i W_i^T (X_i - W_i phihat)`` is stepped implicitly,
``(I + h k_cl Gamma S) phihat+ = phihat + h k_cl Gamma b`` with ``h`` the sample interval [s].
No ``tau`` is needed, so the task need not be square: any logged joints, any measured axes.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.identify_settings import IdentifySettings
from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.laws import update_law_step
from adaptkin.estimation.robust import ResidualGate
from adaptkin.estimation.windows import WindowBuffer
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor

__all__ = ["LearningLawEstimator"]


class LearningLawEstimator:
    """Streaming history-stack estimator without a controller (learning law alone).

    Call :meth:`observe` once per sample. Missing measurements (NaN in ``x``) are skipped.

    Args:
        regressor: Regressor of the nominal robot, parameters and (possibly non-square) task.
        settings: Windows, stack and gains.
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
        m, p = regressor.task.dim, len(parameters)
        initial = parameters.nominal if phi_initial is None else phi_initial
        self.phi_hat = parameters.check(initial, "phi_initial").copy()
        s = self.settings
        self.stack: HistoryStack | InformationSum = (
            InformationSum(p, m, s.min_excitation)
            if s.information == "sum"
            else HistoryStack(s.stack_size, p, m, s.min_excitation)
        )
        self._gamma = np.full(p, self.settings.adaptation_gain)
        self._no_W, self._no_e = np.zeros((m, p)), np.zeros(m)
        self.gate = ResidualGate(self.settings.gate)
        self._windows = WindowBuffer(s.window, s.record_interval, s.max_window_ratio)
        self._last_t: float | None = None
        #: Every candidate window: (t_end, W, X, accepted by the gate).
        self.candidates: list[tuple[float, np.ndarray, np.ndarray, bool]] = []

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
        if np.all(np.isfinite(x)):
            kin = self.regressor.evaluate(q_full)
            self._offer(t, kin.Y, x - kin.c)
        if self._last_t is not None:
            # update law (11) without the tracking term (no controller in the loop)
            self.phi_hat = update_law_step(
                self.phi_hat,
                t - self._last_t,
                self._gamma,
                self._no_W,
                self._no_e,
                self.settings.learning_gain,
                self.stack.S,
                self.stack.b,
            )
        self._last_t = t

    def _offer(self, t: float, Y: np.ndarray, x_net: np.ndarray) -> None:
        due = self._windows.push(t, x_net, Y)
        if due is None:
            return
        start, end = due
        W, X = end.Y - start.Y, end.x_net - start.x_net
        if np.linalg.norm(W) < self.settings.min_excitation:
            return
        accepted = self.gate.accept(float(np.linalg.norm(X - W @ self.phi_hat)))
        self.candidates.append((t, W, X, accepted))
        if accepted:
            self.stack.consider(W, X, t)
