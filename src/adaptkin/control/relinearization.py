"""When the full-model controller re-linearises, and on what
(:mod:`adaptkin.control.geometric_controller`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptkin.exceptions import InvalidArgument

__all__ = ["RelinearizationSettings"]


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
        chunk: Reservoir points re-linearised per control step while the information is
            rebuilt (the rebuild is spread over steps; the old information drives the estimate
            until the new one is complete).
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

    def __post_init__(self) -> None:
        for name in ("threshold", "refresh", "refresh_ratio", "min_interval", "record_interval"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.chunk < 1:
            raise InvalidArgument("chunk", f"must be >= 1, got {self.chunk}")
        if self.probes < 1:
            raise InvalidArgument("probes", f"must be >= 1, got {self.probes}")
        if self.reservoir < 2:
            raise InvalidArgument("reservoir", f"must be >= 2, got {self.reservoir}")
