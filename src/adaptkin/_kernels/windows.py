r"""The window ring of the window integrals (12)-(13): :func:`window_push`.

The rule is documented in :mod:`adaptkin.estimation.windows`, whose class calls this kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Tolerance [s] on time comparisons (as :data:`adaptkin.estimation.windows.TIME_TOLERANCE`).
TIME_TOLERANCE = 1e-12

#: :func:`window_push` results.
NOT_DUE, DUE, GROW = 0, 1, -1


@njit(cache=True)
def window_push(
    ring: np.ndarray,
    wi: np.ndarray,
    wf: np.ndarray,
    t: float,
    x_net: np.ndarray,
    Y: np.ndarray,
    window: float,
    record_interval: float,
    max_window_ratio: float,
) -> int:
    """Append a sample to the ring; say whether a window ending at ``t`` is due.

    ``ring`` (C, 1 + m + m p) holds rows ``[t, x_net, Y.ravel()]``; ``wi = [start, length]``,
    ``wf = [last_record_t]``. Keeps the newest sample at or before ``t - window`` as the oldest.
    Returns :data:`DUE` (the window runs from row ``wi[0]`` to the newest row), :data:`NOT_DUE`,
    or :data:`GROW` when the ring is full and nothing may be dropped (nothing changed; grow the
    ring and push again).
    """
    capacity = ring.shape[0]
    start, length = wi[0], wi[1]
    cutoff = t - window + TIME_TOLERANCE
    if length == capacity:
        # the push below would drop the oldest only if the second oldest is old enough
        if not (length >= 2 and ring[(start + 1) % capacity, 0] <= cutoff):
            return GROW
        start = (start + 1) % capacity
        length -= 1
    end = (start + length) % capacity
    m = x_net.shape[0]
    ring[end, 0] = t
    for r in range(m):
        ring[end, 1 + r] = x_net[r]
    k = 1 + m
    for r in range(Y.shape[0]):
        for c in range(Y.shape[1]):
            ring[end, k] = Y[r, c]
            k += 1
    length += 1
    while length > 2 and ring[(start + 1) % capacity, 0] <= cutoff:
        start = (start + 1) % capacity
        length -= 1
    wi[0], wi[1] = start, length
    t_start = ring[start, 0]
    if (
        t_start > cutoff
        or t - wf[0] < record_interval - TIME_TOLERANCE
        or t - t_start > max_window_ratio * window
    ):
        return NOT_DUE
    wf[0] = t
    return DUE
