"""The full-model controller's reservoir of absolute points ``(q_i, x_i, R_i)``
(:mod:`adaptkin.control.geometric_controller`): what the information is rebuilt from at a new
linearisation.

A measured sample is kept at most every ``record_interval`` [s]; when ``capacity`` points are
kept, every other one is dropped and from then on only every ``stride``-th offered point is kept
(``stride`` doubles at each thinning), so that the points stay spread over the whole run.
"""

from __future__ import annotations

import numpy as np

from adaptkin.exceptions import InvalidArgument

__all__ = ["Reservoir"]


class Reservoir:
    """Kept absolute points of a run (module docstring).

    Attributes:
        q: Configurations (capacity, nq); the first :attr:`count` rows are kept points.
        x: Measured points (capacity, 3) [m].
        R: Measured orientations (capacity, 3, 3).
        count: Points kept.
        stride: Every ``stride``-th offered point is kept (1 until the first thinning).
        seen: Points offered (after the ``record_interval`` rule).
        last_kept: Time of the last offered point [s] (``-inf`` before the first).
    """

    def __init__(self, capacity: int, nq: int) -> None:
        # np.full writes every page now (np.zeros would map them at the steps' first writes,
        # a page fault every few dozen steps)
        self.q = np.full((capacity, nq), 0.0)
        self.x = np.full((capacity, 3), 0.0)
        self.R = np.full((capacity, 3, 3), 0.0)
        self.count = 0
        self.stride = 1
        self.seen = 0
        self.last_kept = -np.inf

    def offer(
        self, t: float, q: np.ndarray, x: np.ndarray, R: np.ndarray, record_interval: float
    ) -> bool:
        """Keep the point if the rules allow (module docstring); returns whether the reservoir
        was thinned (the kept points' indices moved)."""
        if t - self.last_kept < record_interval - 1e-12:
            return False
        self.last_kept = t
        self.seen += 1
        if self.seen % self.stride:
            return False
        k = self.count
        self.q[k], self.x[k], self.R[k] = q, x, R
        self.count += 1
        if self.count < len(self.q):
            return False
        half = self.count // 2  # thin: keep every other point
        for array in (self.q, self.x, self.R):
            array[:half] = array[: 2 * half : 2].copy()
        self.count = half
        self.stride *= 2
        return True

    def state_dict(self, prefix: str = "reservoir.") -> dict[str, np.ndarray]:
        """The kept points and the counters (copies)."""
        n = self.count
        return {
            prefix + "q": self.q[:n].copy(),
            prefix + "x": self.x[:n].copy(),
            prefix + "R": self.R[:n].copy(),
            prefix + "counters": np.array([self.count, self.stride, self.seen], dtype=np.int64),
            prefix + "last_kept": np.array(self.last_kept),
        }

    def load_state_dict(self, state: dict[str, np.ndarray], prefix: str = "reservoir.") -> None:
        """Restore a :meth:`state_dict` (checked first; nothing changes on an error).

        Raises:
            InvalidArgument: A key is missing, or the shapes do not fit this reservoir.
        """
        keys = [prefix + k for k in ("q", "x", "R", "counters", "last_kept")]
        missing = [k for k in keys if k not in state]
        if missing:
            raise InvalidArgument("state", f"lacks {', '.join(missing)}")
        q, x, R, counters, last = (np.asarray(state[k]) for k in keys)
        n = int(counters[0]) if counters.shape == (3,) else -1
        if not (
            0 <= n < len(self.q)
            and q.shape == (n, self.q.shape[1])
            and x.shape == (n, 3)
            and R.shape == (n, 3, 3)
            and int(counters[1]) >= 1
            and last.shape == ()
            and np.all(np.isfinite(q))
            and np.all(np.isfinite(x))
            and np.all(np.isfinite(R))
        ):
            raise InvalidArgument(
                "state",
                f"the reservoir does not fit (capacity {len(self.q)}, nq {self.q.shape[1]})",
            )
        self.q[:n], self.x[:n], self.R[:n] = q, x, R
        self.count, self.stride, self.seen = (int(v) for v in counters)
        self.last_kept = float(last)
