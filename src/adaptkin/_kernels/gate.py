r"""The outlier gate on window residuals: :func:`gate_accept`.

The rule is documented in :mod:`adaptkin.estimation.robust`, whose class calls this kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def gate_accept(
    residuals: np.ndarray,
    gi: np.ndarray,
    ratio: float,
    warmup: int,
    floor: float,
    residual: float,
) -> bool:
    """The rule of :class:`adaptkin.estimation.robust.ResidualGate`: accept when past the warm-up
    and
    ``residual <= ratio * max(median(recent), floor)``; ``residual`` then enters the memory.

    ``residuals`` (memory,) is a ring; ``gi = [seen, rejected, next, length]``.
    """
    length = gi[3]
    scale = math.inf
    if length > 0:
        scale = max(np.median(residuals[:length]), floor)
    gi[0] += 1
    past_warmup = gi[0] > warmup
    ok = past_warmup and residual <= ratio * scale
    memory = residuals.shape[0]
    residuals[gi[2]] = residual
    gi[2] = (gi[2] + 1) % memory
    gi[3] = min(length + 1, memory)
    if past_warmup and not ok:
        gi[1] += 1
    return ok
