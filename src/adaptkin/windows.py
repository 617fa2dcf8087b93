r"""Window integrals (12)-(13) of the paper from positions only, for irregular samples.

For translation parameters ``x = Y(q) phi + c(q)`` exactly (:mod:`adaptkin.regressor`), so

.. math::

    \mathcal X_i = \int_{t_i - \Delta t}^{t_i} \dot x = (x - c)(t_i) - (x - c)(t_i - \Delta t),
    \qquad
    \mathcal W_i = \int_{t_i - \Delta t}^{t_i} W = Y(q(t_i)) - Y(q(t_i - \Delta t)),

and ``X_i = W_i phi`` for the true arm: no velocity sensing, no quadrature, no drift. With
irregular sample times the window runs from the newest sample at or before ``t_i - dt_w`` to
``t_i``; a window longer than ``max_window_ratio * dt_w`` (it spans a gap in the data) is not
formed. Units: ``x_net`` [m], ``Y`` [m/m], times [s].
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

#: Tolerance [s] on time comparisons (sample times such as ``k * dt`` round in their last bits).
TIME_TOLERANCE = 1e-12


@dataclass
class Sample:
    """One measured sample of a window.

    Attributes:
        t: Time [s].
        x_net: ``x - c(q)`` on the task rows [m].
        Y: Position regressor ``Y(q)`` (m, p).
    """

    t: float
    x_net: np.ndarray
    Y: np.ndarray


class WindowBuffer:
    """The samples of the last window, and the schedule of window offers.

    Args:
        window: Window length ``dt_w`` [s].
        record_interval: Least time between two windows formed [s] (0: every sample).
        max_window_ratio: Longest window formed, in units of ``window``.
    """

    def __init__(self, window: float, record_interval: float, max_window_ratio: float) -> None:
        self.window = float(window)
        self.record_interval = float(record_interval)
        self.max_window_ratio = float(max_window_ratio)
        self.samples: deque[Sample] = deque()
        self.last_record_t = -np.inf

    def __len__(self) -> int:
        return len(self.samples)

    def push(self, t: float, x_net: np.ndarray, Y: np.ndarray) -> tuple[Sample, Sample] | None:
        """Add a sample; return ``(start, end)`` when a window ending at ``t`` is due.

        Keeps the newest sample at or before ``t - window`` as the oldest one. A window is due
        when a full one exists, ``record_interval`` has passed since the last one, and it is no
        longer than ``max_window_ratio * window``.
        """
        samples = self.samples
        end = Sample(t, x_net, Y)
        samples.append(end)
        cutoff = t - self.window + TIME_TOLERANCE
        while len(samples) > 2 and samples[1].t <= cutoff:
            samples.popleft()
        start = samples[0]
        if (
            start.t > cutoff
            or t - self.last_record_t < self.record_interval - TIME_TOLERANCE
            or t - start.t > self.max_window_ratio * self.window  # a gap: too long
        ):
            return None
        self.last_record_t = t
        return start, end

    def restore(self, samples: Iterable[Sample], last_record_t: float) -> None:
        """Set the buffer's content (from a saved state)."""
        self.samples = deque(samples)
        self.last_record_t = float(last_record_t)
