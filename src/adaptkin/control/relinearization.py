"""When the full-model controller re-linearises, and on what
(:mod:`adaptkin.control.geometric_controller`): :class:`RelinearizationSettings`, and the test
of whether the information's first-order models still hold at a new linearisation
(:func:`first_order_error`, on points of the :class:`~adaptkin.control.reservoir.Reservoir`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.control.reservoir import Reservoir
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import Linearization

__all__ = ["RelinearizationSettings", "first_order_error", "net_measurement"]


@dataclass(frozen=True)
class RelinearizationSettings:
    """When and on what the full model is re-linearised (module docstring).

    Attributes:
        threshold: Re-linearise when an estimate moved this far from ``theta_L`` [m or rad].
        refresh, refresh_ratio: Rebuild the information from the reservoir when the first-order
            models of the points it holds are off, at the new ``theta_L``, by more than
            ``max(refresh, refresh_ratio * residual RMS)`` [m] (measured on ``probes``
            reservoir points against each linearisation the information holds; the residual
            RMS is that of the same points, the noise once converged); otherwise keep it.
        probes: Reservoir points on which that error is measured.
        chunk: Fewest reservoir points re-linearised per control step while the information is
            rebuilt (the rebuild is spread over steps; the old information drives the estimate
            until the new one is complete).
        rebuild_steps: Most control steps a rebuild takes: a step re-linearises
            ``max(chunk, ceil(left / steps left))`` points, so that a rebuild from a large
            reservoir (late in a run) ends as soon as one from a small one, at more points per
            step (about 4 us each on the UR5's full model).
        min_interval: Least time between two re-linearisations [s].
        reservoir: Most absolute points kept for re-linearisation.
        record_interval: Least time between two kept points [s].
    """

    threshold: float = 1e-7
    refresh: float = 1e-9
    refresh_ratio: float = 0.01
    probes: int = 16
    min_interval: float = 0.25
    reservoir: int = 20000
    record_interval: float = 0.0
    chunk: int = 4
    rebuild_steps: int = 500

    def __post_init__(self) -> None:
        for name in ("threshold", "refresh", "refresh_ratio", "min_interval", "record_interval"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.chunk < 1:
            raise InvalidArgument("chunk", f"must be >= 1, got {self.chunk}")
        if self.rebuild_steps < 1:
            raise InvalidArgument("rebuild_steps", f"must be >= 1, got {self.rebuild_steps}")
        if self.probes < 1:
            raise InvalidArgument("probes", f"must be >= 1, got {self.probes}")
        if self.reservoir < 2:
            raise InvalidArgument("reservoir", f"must be >= 2, got {self.reservoir}")


def net_measurement(
    lin: Linearization, q: np.ndarray, x: np.ndarray, R: np.ndarray, rows: Sequence[int],
    orientation_weight: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``(Y, x_net)`` of a measured sample at ``lin`` on the task ``rows`` (numpy): position
    rows ``x - x(q; theta_L)``, orientation rows ``w_R log3(R R(q; theta_L)^T)`` (those rows of
    ``Y`` times ``w_R``), plus ``Y theta_L``."""
    m = lin.evaluate(q)
    rows = list(rows)
    Y = m.Y[rows].copy()
    r = np.empty(len(rows))
    rot = pin.log3(R @ m.R.T) if any(row >= 3 for row in rows) else np.zeros(3)
    for k, row in enumerate(rows):
        if row < 3:
            r[k] = x[row] - m.x[row]
        else:
            r[k] = orientation_weight * rot[row - 3]
            Y[k] *= orientation_weight
    return Y, r + Y @ lin.theta


def first_order_error(
    lin: Linearization, held: Sequence[Linearization], reservoir: Reservoir, probes: int,
    rows: Sequence[int], orientation_weight: float,
) -> tuple[float, float]:  # fmt: skip
    """``(largest error, residual RMS)`` [m, weighted rad] of the first-order models the
    information holds, at ``lin.theta``: ``|f(q; theta) - f(q; theta_h) - Y(q; theta_h)
    (theta - theta_h)|`` on ``probes`` points of the reservoir, for the two ``held``
    linearisations farthest from ``theta``; and the RMS of those points' residuals at
    ``theta``."""
    res = reservoir
    step = max(1, res.count // probes)
    farthest = sorted(held, key=lambda h: -float(np.max(np.abs(lin.theta - h.theta))))[:2]
    worst, squares = 0.0, []
    for k in range(0, res.count, step):
        q, x, R = res.q[k], res.x[k], res.R[k]
        Y, x_net = net_measurement(lin, q, x, R, rows, orientation_weight)
        exact = x_net - Y @ lin.theta  # residual at theta
        squares.append(float(exact @ exact) / exact.size)
        for h in farthest:
            Yh, x_net_h = net_measurement(h, q, x, R, rows, orientation_weight)
            worst = max(worst, float(np.max(np.abs(exact - (x_net_h - Yh @ lin.theta)))))
    return worst, float(np.sqrt(np.mean(squares))) if squares else 0.0
