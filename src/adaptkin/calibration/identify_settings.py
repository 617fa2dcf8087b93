"""Settings of identification from a measurement log: windows, stack, gains, robust rules.

Shared by the streaming estimator (:mod:`adaptkin.calibration.streaming`) and the batch fits of
:func:`adaptkin.calibration.log_identification.identify_from_log`; times in [s], thresholds in
robust standard deviations (MAD), ``rcond`` relative to the largest singular value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adaptkin.estimation.estimator import EstimatorSettings
from adaptkin.estimation.robust import GateSettings
from adaptkin.exceptions import InvalidArgument

__all__ = ["IdentifySettings"]


@dataclass(frozen=True)
class IdentifySettings:
    """Choices for identification from logs.

    Attributes:
        window: Window ``dt_w`` [s]. Logs are sampled at 100-1000 Hz with 0.1 mm-class noise; the
            signal of ``X_i`` grows with the window and its noise does not, so logs use longer
            windows than the control loop: 0.2 s.
        record_interval: Time between candidate windows [s]: 0, a window at every sample, so
            that with ``absolute_points`` every measured sample (but those the gate rejects)
            enters the information, as it enters the batch fit, and the streaming estimate
            reaches it. Successive windows then share samples, which correlates their noise but
            leaves the least-squares fixed point unbiased.
        max_window_ratio: Skip a window whose span exceeds this times ``window`` (gaps).
        stack_size: History stack size N with ``information="stack"``: 100.
        information: ``"sum"`` (default): every accepted window is summed into the learning
            term's ``S``, ``b`` (:class:`~adaptkin.estimation.history_stack.InformationSum`), so the
            streaming estimate is least squares over all windows so far; ``"stack"``: the
            paper's history stack of ``stack_size`` points. The stack maximises
            ``lambda_min(S)``, which is round-off when parameters the windows cannot see are
            selected (the full chain: the base translation), so its choice of points, and the
            streaming estimate, then depend on rounding.
        learning_gain: ``k_cl``.
        adaptation_gain: ``Gamma`` (scalar).
        min_excitation: Smallest ``||W_i||_F`` recorded.
        gate: Robust rule for the information (the outlier gate on windows).
        absolute_points: Offer each accepted window's end sample as an absolute point
            ``(Y(q_i), x_i - c(q_i))`` too, so the streaming estimate sees what only absolute
            positions see (the base translation) and reaches the batch fit.
        outlier_threshold: Batch rejection threshold, in robust standard deviations (MAD).
        rcond: Relative singular-value cut-off of the well-determined subspace.
    """

    window: float = 0.2
    record_interval: float = 0.0
    max_window_ratio: float = 3.0
    stack_size: int = 100
    information: str = "sum"
    learning_gain: float = 1e4
    adaptation_gain: float = 0.5
    min_excitation: float = 1e-3
    gate: GateSettings = field(default_factory=GateSettings)
    absolute_points: bool = True
    outlier_threshold: float = 5.0
    rcond: float = 1e-3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.window) and self.window > 0):
            raise InvalidArgument("window", f"must be a finite time > 0 s, got {self.window!r}")
        if not (np.isfinite(self.record_interval) and self.record_interval >= 0):
            raise InvalidArgument(
                "record_interval", f"must be finite and >= 0 s, got {self.record_interval!r}"
            )
        if not self.max_window_ratio >= 1:
            raise InvalidArgument(
                "max_window_ratio", f"must be >= 1, got {self.max_window_ratio!r}"
            )
        if not 0 < self.rcond < 1:
            raise InvalidArgument("rcond", f"must be in (0, 1), got {self.rcond}")
        if self.information not in ("sum", "stack"):
            raise InvalidArgument(
                "information", f"must be 'sum' or 'stack', got {self.information!r}"
            )

    def estimator(self) -> EstimatorSettings:
        """The streaming estimator's part of these settings (no bounds: a log's estimate is not
        projected)."""
        return EstimatorSettings(
            adaptation_gain=self.adaptation_gain,
            learning_gain=self.learning_gain,
            information=self.information,
            stack_size=int(self.stack_size),
            window=self.window,
            record_interval=self.record_interval,
            max_window_ratio=self.max_window_ratio,
            min_excitation=self.min_excitation,
            absolute_points=self.absolute_points,
            gate=self.gate,
            bounds=(-np.inf, np.inf),
        )
