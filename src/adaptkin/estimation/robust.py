r"""Robust rule against measurement outliers (a tracker glitch of centimetres) in the stream.

:class:`ResidualGate`: before a window ``(W_i, X_i)`` is offered to the history stack, its
residual under the current estimate, ``r_i = ||X_i - W_i phihat||`` [m], is compared with the
median of the last ``memory`` residuals. The window is rejected when
``r_i > ratio * max(median, floor)``. The first ``warmup`` windows only feed the median (they are
never recorded), so a glitch at the start cannot enter the stack. The median follows the estimate
as it converges (large residuals while ``phihat`` is wrong, the noise level later), and a single
outlier barely moves it.

The batch counterpart, least squares with residual-based rejection, is
:func:`adaptkin.calibration.batch.robust_lstsq`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptkin._kernels.gate import gate_accept
from adaptkin.exceptions import InvalidArgument


@dataclass(frozen=True)
class GateSettings:
    """Settings of :class:`ResidualGate`.

    Attributes:
        ratio: Reject a window whose residual exceeds ``ratio`` times the running median.
        memory: Number of recent residuals in the running median.
        warmup: Windows seen before any is accepted.
        floor: Smallest scale [m], so noise-free data are not rejected for rounding errors.
    """

    ratio: float = 5.0
    memory: int = 50
    warmup: int = 10
    floor: float = 1e-7

    def __post_init__(self) -> None:
        if not np.isfinite(self.ratio) or self.ratio <= 1:
            raise InvalidArgument("ratio", f"must be > 1, got {self.ratio}")
        if self.memory < 1 or self.warmup < 0:
            raise InvalidArgument("memory", "memory must be >= 1 and warmup >= 0")


class ResidualGate:
    """Running-median residual test for windows offered to a history stack.

    The rule runs compiled (:func:`adaptkin._kernels.gate.gate_accept`) on a ring of the last
    ``memory`` residuals, the kernel the estimator's step calls.

    Args:
        settings: Ratio, memory, warm-up and floor.
        arrays: Storage instead of new arrays (views of a controller's buffer): ``residuals``
            (memory,) float and ``counts`` (4,) int ``[seen, rejected, next, length]``.
    """

    def __init__(
        self, settings: GateSettings | None = None, arrays: Mapping[str, np.ndarray] | None = None
    ) -> None:
        self.settings = settings or GateSettings()
        memory = self.settings.memory
        if arrays is None:
            arrays = {"residuals": np.zeros(memory), "counts": np.zeros(4, dtype=np.int64)}
        self._ring, self._counts = arrays["residuals"], arrays["counts"]

    @property
    def seen(self) -> int:
        """Residuals offered so far."""
        return int(self._counts[0])

    @property
    def rejected(self) -> int:
        """Windows rejected after the warm-up."""
        return int(self._counts[1])

    @property
    def residuals(self) -> np.ndarray:
        """The residuals in memory [m], oldest first (a copy)."""
        nxt, length = int(self._counts[2]), int(self._counts[3])
        if length < self._ring.size:
            return self._ring[:length].copy()
        return np.concatenate([self._ring[nxt:], self._ring[:nxt]])

    def accept(self, residual: float) -> bool:
        """Record ``residual`` [m] and say whether its window may be offered to the stack.

        Accepted when past the warm-up and ``residual <= ratio * max(median, floor)``; an
        outlier enters the median's memory too (one value barely moves a median).
        """
        s = self.settings
        return bool(
            gate_accept(self._ring, self._counts, s.ratio, s.warmup, s.floor, float(residual))
        )

    def state(self) -> dict[str, np.ndarray]:
        """Arrays that restore the gate exactly."""
        return {
            "residuals": self.residuals,
            "counts": np.array([self.seen, self.rejected], dtype=np.int64),
        }

    def load(self, state: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state`."""
        values = np.asarray(state["residuals"], dtype=float)[-self._ring.size :]
        self._ring[:] = 0.0
        self._ring[: values.size] = values
        seen, rejected = (int(v) for v in state["counts"])
        self._counts[:] = [seen, rejected, values.size % self._ring.size, values.size]
