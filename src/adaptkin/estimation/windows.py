r"""Window integrals (12)-(13) of the paper from positions only, for irregular samples.

For translation parameters ``x = Y(q) phi + c(q)`` exactly (:mod:`adaptkin.model.regressor`), so

.. math::

    \mathcal X_i = \int_{t_i - \Delta t}^{t_i} \dot x = (x - c)(t_i) - (x - c)(t_i - \Delta t),
    \qquad
    \mathcal W_i = \int_{t_i - \Delta t}^{t_i} W = Y(q(t_i)) - Y(q(t_i - \Delta t)),

and ``X_i = W_i phi`` for the true arm: no velocity sensing, no quadrature, no drift. With
irregular sample times the window runs from the newest sample at or before ``t_i - dt_w`` to
``t_i``; a window longer than ``max_window_ratio * dt_w`` (it spans a gap in the data) is not
formed. Units: ``x_net`` [m], ``Y`` [m/m], times [s].

**Slow samples.** A window needs a sample at least ``dt_w`` and at most
``max_window_ratio * dt_w`` before its end, so no window forms when the sample period exceeds
``max_window_ratio * dt_w`` (0.03 s for the controller's 0.01 s: below ~33 Hz), and nothing is
learnt. :func:`window_for_period` lengthens the window to :data:`WINDOW_PERIODS` sample periods
when it is shorter, ``dt_w = max(dt_w, 2 dt)``; the simulations
(:class:`adaptkin.sim.experiment.Experiment`) and identification from logs
(:func:`adaptkin.calibration.log_identification.identify_from_log`, with the log's median
period) use it. Two periods, not one, so that a jittered log still finds a sample in
``[t - 3 dt_w, t - dt_w]``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from adaptkin._kernels.state import RING_ROWS
from adaptkin._kernels.windows import DUE, GROW, TIME_TOLERANCE, window_push

__all__ = [
    "DUE",
    "GROW",
    "RING_ROWS",
    "TIME_TOLERANCE",
    "WINDOW_PERIODS",
    "Sample",
    "WindowBuffer",
    "grown_ring",
    "window_for_period",
]

#: Fewest sample periods in a window (:func:`window_for_period`).
WINDOW_PERIODS = 2


def window_for_period(window: float, period: float) -> float:
    """The window [s] used with samples every ``period`` [s]: ``max(window, WINDOW_PERIODS *
    period)`` (module docstring); ``window`` itself when the period is unknown (not > 0)."""
    if not (np.isfinite(period) and period > 0):
        return window
    return max(window, WINDOW_PERIODS * period)


def grown_ring(ring: np.ndarray, span: np.ndarray) -> np.ndarray:
    """A ring of twice the rows holding ``ring``'s samples in order; ``span`` (``[start,
    length]``) is set to ``[0, length]``."""
    start, length = int(span[0]), int(span[1])
    capacity = ring.shape[0]
    rows = ring[(start + np.arange(length)) % capacity] if capacity else ring
    grown = np.zeros((max(2 * capacity, RING_ROWS), ring.shape[1]))
    grown[:length] = rows
    span[:] = [0, length]
    return grown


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

    Samples are rows ``[t, x_net, Y.ravel()]`` of a ring (:func:`adaptkin._kernels.windows.
    window_push`, the kernel the estimator's step calls); the ring doubles when a window
    holds more samples than it has rows.

    Args:
        window: Window length ``dt_w`` [s].
        record_interval: Least time between two windows formed [s] (0: every sample).
        max_window_ratio: Longest window formed, in units of ``window``.
        dim, n_params: Shape (m, p) of ``Y``; taken from the first sample when not given.
        arrays: Scalar storage instead of new arrays (views of a controller's buffer):
            ``wi`` (2,) int ``[start, length]`` and ``wf`` (1,) float ``[last_record_t]``.
    """

    def __init__(
        self,
        window: float,
        record_interval: float,
        max_window_ratio: float,
        dim: int | None = None,
        n_params: int | None = None,
        arrays: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        self.window = float(window)
        self.record_interval = float(record_interval)
        self.max_window_ratio = float(max_window_ratio)
        if arrays is None:
            arrays = {"wi": np.zeros(2, dtype=np.int64), "wf": np.zeros(1)}
        self._wi, self._wf = arrays["wi"], arrays["wf"]
        self._wi[:] = 0
        self._wf[0] = -np.inf
        self._shape: tuple[int, int] | None = None
        #: The ring (C, 1 + m + m p); replaced by a larger one when it grows.
        self.ring = np.zeros((0, 0))
        if dim is not None and n_params is not None:
            self._allocate(int(dim), int(n_params))

    def _allocate(self, m: int, p: int, capacity: int = RING_ROWS) -> None:
        self._shape = (m, p)
        self.ring = np.zeros((capacity, 1 + m + m * p))

    def __len__(self) -> int:
        return int(self._wi[1])

    @property
    def last_record_t(self) -> float:
        """End time [s] of the last window formed (``-inf`` before the first)."""
        return float(self._wf[0])

    def grow(self) -> None:
        """Double the ring's rows, keeping the samples in order."""
        self.ring = grown_ring(self.ring, self._wi)

    def _rows(self) -> np.ndarray:
        start, length = int(self._wi[0]), int(self._wi[1])
        capacity = self.ring.shape[0]
        return self.ring[(start + np.arange(length)) % capacity] if capacity else self.ring

    def _sample(self, row: np.ndarray) -> Sample:
        assert self._shape is not None
        m, p = self._shape
        return Sample(float(row[0]), row[1 : 1 + m].copy(), row[1 + m :].reshape(m, p).copy())

    @property
    def samples(self) -> list[Sample]:
        """The samples of the current window, oldest first (copies)."""
        return [self._sample(row) for row in self._rows()]

    def push(self, t: float, x_net: np.ndarray, Y: np.ndarray) -> tuple[Sample, Sample] | None:
        """Add a sample; return ``(start, end)`` when a window ending at ``t`` is due.

        Keeps the newest sample at or before ``t - window`` as the oldest one. A window is due
        when a full one exists, ``record_interval`` has passed since the last one, and it is no
        longer than ``max_window_ratio * window``.
        """
        x_net = np.ascontiguousarray(x_net, dtype=float)
        Y = np.ascontiguousarray(Y, dtype=float)
        if self._shape is None:
            self._allocate(*Y.shape)
        while True:  # GROW: the ring is full and nothing changed; grow it and push again
            status = window_push(
                self.ring, self._wi, self._wf, float(t), x_net, Y, self.window,
                self.record_interval, self.max_window_ratio,
            )  # fmt: skip
            if status != GROW:
                break
            self.grow()
        if status != DUE:
            return None
        start, length = int(self._wi[0]), int(self._wi[1])
        capacity = self.ring.shape[0]
        return (
            self._sample(self.ring[start]),
            self._sample(self.ring[(start + length - 1) % capacity]),
        )

    def restore(self, samples: Iterable[Sample], last_record_t: float) -> None:
        """Set the buffer's content (from a saved state)."""
        samples = list(samples)
        if samples and self._shape is None:
            self._allocate(*np.shape(samples[0].Y))
        if self._shape is not None:
            capacity = max(RING_ROWS, self.ring.shape[0])
            while capacity < len(samples):
                capacity *= 2
            self._allocate(*self._shape, capacity=capacity)
            for k, sample in enumerate(samples):
                self.ring[k, 0] = sample.t
                self.ring[k, 1 : 1 + self._shape[0]] = sample.x_net
                self.ring[k, 1 + self._shape[0] :] = np.ravel(sample.Y)
        self._wi[:] = [0, len(samples)]
        self._wf[0] = float(last_record_t)
