r"""Robust rules against measurement outliers (a tracker glitch of centimetres).

Two rules, one for the streaming stack and one for batch fits, both scaled by the data:

* :class:`ResidualGate` (streaming): before a window ``(W_i, X_i)`` is offered to the history
  stack, its residual under the current estimate, ``r_i = ||X_i - W_i phihat||`` [m], is compared
  with the median of the last ``memory`` residuals. The window is rejected when
  ``r_i > ratio * max(median, floor)``. The first ``warmup`` windows only feed the median (they
  are never recorded), so a glitch at the start cannot enter the stack. The median follows the
  estimate as it converges (large residuals while ``phihat`` is wrong, the noise level later), and
  a single outlier barely moves it.
* :func:`robust_lstsq` (batch): least squares, then residual-based rejection: the scale is
  ``s = 1.4826 MAD(r)`` of all residual components (the standard deviation for Gaussian noise);
  every observation (group of rows) with a component beyond ``threshold * s`` is rejected and the
  rest refitted, until the rejected set no longer changes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from adaptkin._kernels.gate import gate_accept
from adaptkin.exceptions import InvalidArgument

#: ``1.4826 MAD`` estimates the standard deviation of Gaussian data.
MAD_TO_STD = 1.4826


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


@dataclass
class RobustFit:
    """Result of :func:`robust_lstsq`.

    Attributes:
        z: Solution in the coordinates of the columns given.
        keep: Mask (G,) of the observation groups kept.
        sigma: Residual standard deviation per row [units of y], ``sqrt(RSS / (rows - r))``.
        iterations: Refits done.
    """

    z: np.ndarray
    keep: np.ndarray
    sigma: float
    iterations: int


def robust_lstsq(
    A: np.ndarray,
    y: np.ndarray,
    group: int,
    threshold: float = 5.0,
    max_iterations: int = 10,
    floor: float = 1e-9,
) -> RobustFit:
    """Least squares ``A z = y`` with residual-based rejection of whole observations.

    Rows come in groups of ``group`` (the axes of one sample or window). After each fit, the
    scale ``s = 1.4826 MAD`` of the kept residual components is computed and every group with a
    component beyond ``threshold * s`` (of the current fit) is dropped; refit until the kept set is
    stable.

    Args:
        A: (G * group, r) full column rank.
        y: (G * group,).
        group: Rows per observation.
        threshold: Rejection threshold in robust standard deviations.
        max_iterations: Upper bound on refits.
        floor: Smallest scale [units of y], so noise-free data are not rejected for rounding.
    """
    G = A.shape[0] // group
    keep = np.ones(G, dtype=bool)
    z = np.zeros(A.shape[1])
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        rows = np.repeat(keep, group)
        z = np.linalg.lstsq(A[rows], y[rows], rcond=None)[0]
        r = (y - A @ z).reshape(G, group)
        kept = r[keep].ravel()
        scale = max(MAD_TO_STD * float(np.median(np.abs(kept - np.median(kept)))), floor)
        new_keep = np.all(np.abs(r) <= threshold * scale, axis=1)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    rows = np.repeat(keep, group)
    dof = max(int(rows.sum()) - A.shape[1], 1)
    rss = float(np.sum((y[rows] - A[rows] @ z) ** 2))
    return RobustFit(z, keep, float(np.sqrt(rss / dof)), iterations)
