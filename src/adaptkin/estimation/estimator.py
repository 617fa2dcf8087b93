r"""The estimator: window -> gate -> information (stack or sum) -> update law (11) -> projection.

One estimator serves the streaming controller (:class:`adaptkin.control.controller.
AdaptiveController`, whose compiled step calls the same kernel) and identification from logs
(:mod:`adaptkin.calibration.log_identification`). Per measured sample ``(t, Y(q), x - c(q))``:

* window integrals (12)-(13): ``W_i = Y(t_i) - Y(t_i - dt_w)``, ``X_i = (x - c)(t_i) -
  (x - c)(t_i - dt_w)``, positions only, so ``X_i = W_i phi`` exactly up to noise
  (:mod:`adaptkin.estimation.windows`);
* optionally the outlier gate on ``||X_i - W_i phihat||`` (:mod:`adaptkin.estimation.robust`);
* the information: the paper's history stack or the sum of every point
  (:mod:`adaptkin.estimation.history_stack`), plus, with ``absolute_points``, each accepted
  window's end sample ``(Y(q_i), x_i - c(q_i))``, which also sees constant offsets;
* update law (11), stepped implicitly over the time since the last measured sample,
  ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``, with the
  tracking term ``-Gamma W^T e`` of a controller in the loop (zero otherwise);
* projection onto ``[lower, upper]`` (footnote 3).

The state is one typed object, :class:`adaptkin._kernels.state.EstimatorArrays`, saved and
restored field by field.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin._kernels.estimator import NEED_GROW, estimator_observe, estimator_observe_many
from adaptkin._kernels.state import (
    WINDOW_NONE,
    EstimatorArrays,
    EstimatorState,
    estimator_struct,
)
from adaptkin._kernels.state_dict import arrays_from_dict, arrays_to_dict
from adaptkin.checks import as_vector
from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.robust import GateSettings, ResidualGate
from adaptkin.estimation.windows import RING_ROWS, TIME_TOLERANCE, Sample, grown_ring
from adaptkin.exceptions import InvalidArgument

__all__ = ["DEFAULT_BOUND_HALF_WIDTH", "Estimator", "EstimatorSettings"]

#: Half-width [m] of the default bounds around the initial estimate.
DEFAULT_BOUND_HALF_WIDTH = 0.2


@dataclass(frozen=True)
class EstimatorSettings:
    """Choices of the estimator.

    Attributes:
        adaptation_gain: ``Gamma``, scalar or one per parameter.
        learning_gain: ``k_cl`` of update law (11).
        information: ``"stack"`` (the paper's history stack of ``stack_size`` points) or
            ``"sum"`` (every point summed, none forgotten).
        stack_size: History-stack size N.
        window: Window ``dt_w`` of eqs. (12)-(13) [s].
        record_interval: Least time between two windows formed [s] (0: every sample).
        max_window_ratio: A window longer than this times ``window`` (a gap) is not formed.
        min_excitation: Smallest ``||W_i||_F`` recorded.
        absolute_points: Also offer each accepted window's end sample as an absolute point.
        gate: The outlier gate's settings, or None (off).
        update_interval: Least time between two steps of update law (11) [s]; 0: every
            sample. Points still enter the information at every sample; a longer interval only
            spares the ``p x p`` solve of the implicit step (the full geometric model, p ~ 60).
        bounds: ``(lower, upper)``, scalars or (p,), of the projection, or None for
            ``initial +- DEFAULT_BOUND_HALF_WIDTH``.
    """

    adaptation_gain: float | Sequence[float] = 0.5
    learning_gain: float = 1e4
    information: str = "stack"
    stack_size: int = 20
    window: float = 0.01
    record_interval: float = 0.01
    max_window_ratio: float = 3.0
    min_excitation: float = 1e-3
    absolute_points: bool = False
    gate: GateSettings | None = None
    update_interval: float = 0.0
    bounds: (
        tuple[float | Sequence[float] | np.ndarray, float | Sequence[float] | np.ndarray] | None
    ) = None


class Estimator:
    """The streaming estimator (module docstring) over ``m`` task rows and ``p`` parameters.

    Args:
        settings: The estimator's choices.
        phi_initial: Initial estimate (p,).
        dim: Task rows m.
        rows: Rows of the points that can carry information (default all): a pose task's
            orientation rows are zero in ``Y`` and left out of the products.
    """

    def __init__(
        self,
        settings: EstimatorSettings,
        phi_initial: np.ndarray,
        dim: int,
        rows: Sequence[int] | np.ndarray | None = None,
    ) -> None:
        self.settings = settings
        initial = np.array(phi_initial, dtype=float)
        p = initial.size
        if initial.ndim != 1 or p < 1 or not np.all(np.isfinite(initial)):
            raise InvalidArgument("phi_initial", f"need a finite vector, got {phi_initial!r}")
        self.dim, self.n_params = int(dim), p
        self._rows = np.arange(self.dim) if rows is None else np.asarray(rows, dtype=np.int64)
        gamma = as_vector(settings.adaptation_gain, p, "adaptation_gain")
        if settings.bounds is None:
            lower = initial - DEFAULT_BOUND_HALF_WIDTH
            upper = initial + DEFAULT_BOUND_HALF_WIDTH
        else:
            lower = as_vector(settings.bounds[0], p, "bounds[0]", positive=False)
            upper = as_vector(settings.bounds[1], p, "bounds[1]", positive=False)
            if np.any(lower > upper):
                raise InvalidArgument("bounds", f"lower > upper: {lower} > {upper}")
        outside = np.flatnonzero((initial < lower) | (initial > upper))
        if outside.size:
            shown = ", ".join(
                f"[{k}] {initial[k]:.6g} not in [{lower[k]:.6g}, {upper[k]:.6g}]"
                for k in outside[:3]
            )
            more = f" (and {outside.size - 3} more)" if outside.size > 3 else ""
            raise InvalidArgument(
                "phi_initial", f"{outside.size} of {p} entries outside the bounds: {shown}{more}"
            )
        self._constants = (gamma, lower, upper, initial)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all data: the estimate back to ``phi_initial``, empty information."""
        s = self.settings
        gamma, lower, upper, initial = self._constants
        sums = s.information == "sum"
        gate = s.gate
        m, p = self.dim, self.n_params
        arrays = EstimatorArrays.allocate(
            m, p, 0 if sums else int(s.stack_size), self._rows,
            1 if gate is None else gate.memory, RING_ROWS,
        )  # fmt: skip
        config = arrays.config[0]
        config["learning_gain"] = s.learning_gain
        config["window"] = s.window
        config["record_interval"] = s.record_interval
        config["max_window_ratio"] = s.max_window_ratio
        config["min_excitation2"] = s.min_excitation**2
        config["information_sum"] = int(sums)
        config["absolute_points"] = int(s.absolute_points)
        config["update_interval"] = s.update_interval
        if gate is not None:
            config["gate_on"] = 1
            config["gate_ratio"] = gate.ratio
            config["gate_floor"] = gate.floor
            config["gate_warmup"] = gate.warmup
        arrays.gamma[:], arrays.lower[:], arrays.upper[:] = gamma, lower, upper
        arrays.phi_initial[:] = initial
        arrays.phi[:] = initial
        self._attach(arrays)

    def _attach(self, arrays: EstimatorArrays) -> None:
        """Use ``arrays`` as the state; build the views of the stack, sum and gate on it."""
        self.arrays = arrays
        self.struct: EstimatorState = estimator_struct(arrays)
        s = self.settings
        if s.information == "sum":
            self.information: HistoryStack | InformationSum = InformationSum(
                self.n_params, self.dim, s.min_excitation, _sum_arrays(arrays), self._rows
            )
        else:
            self.information = HistoryStack(
                int(s.stack_size), self.n_params, self.dim, s.min_excitation,
                _stack_arrays(arrays), self._rows,
            )  # fmt: skip
        self.gate = (
            None
            if s.gate is None
            else ResidualGate(
                s.gate, {"residuals": arrays.gate_residuals, "counts": arrays.gate_counts}
            )
        )

    def restart_information(self, S: np.ndarray, b: np.ndarray, count: int) -> None:
        """Replace the information by ``(S, b)`` of ``count`` points, and empty the window ring
        and the pending absolute point (a re-linearised model's information: their samples
        belong to the old linearisation). Information sum only.

        Raises:
            InvalidArgument: A history stack (its points cannot be re-linearised here), or
                ``S``, ``b`` of another size.
        """
        if self.settings.information != "sum":
            raise InvalidArgument("information", "only the information sum can be restarted")
        p = self.n_params
        S = np.asarray(S, dtype=float)
        b = np.asarray(b, dtype=float)
        if S.shape != (p, p) or b.shape != (p,):
            raise InvalidArgument("S", f"expected ({p}, {p}) and ({p},), got {S.shape}, {b.shape}")
        a = self.arrays
        a.S[:] = 0.5 * (S + S.T)
        a.b[:] = b
        a.stack_counts[0] = int(count)
        a.stack_counts[1] += 1
        a.window_span[:] = 0
        a.clock[0]["pending"] = 0

    def grow_ring(self) -> None:
        """Double the window ring's rows (a window holds more samples than it has)."""
        self.arrays.ring = grown_ring(self.arrays.ring, self.arrays.window_span)
        self.struct = estimator_struct(self.arrays)

    def state_dict(self) -> dict[str, np.ndarray]:
        """Every state array (copies), keyed by field name."""
        return arrays_to_dict(self.arrays)

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict` of an estimator of the same sizes.

        Raises:
            InvalidArgument: A field is missing or has another shape or dtype (nothing is
                changed then).
        """
        problems = arrays_from_dict(self.arrays, state)
        if problems:
            raise InvalidArgument("state", "; ".join(problems))
        self._constants = (
            self.arrays.gamma.copy(), self.arrays.lower.copy(), self.arrays.upper.copy(),
            self.arrays.phi_initial.copy(),
        )  # fmt: skip
        self.struct = estimator_struct(self.arrays)

    # ------------------------------------------------------------------ reading
    @property
    def phi_hat(self) -> np.ndarray:
        """The estimate ``phihat`` (p,) (a copy)."""
        return self.arrays.phi.copy()

    @property
    def phi_initial(self) -> np.ndarray:
        """``phihat(0)`` (p,), what :meth:`reset` returns to (a copy)."""
        return self.arrays.phi_initial.copy()

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of the projection (p,) (a copy)."""
        return self.arrays.lower.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of the projection (p,) (a copy)."""
        return self.arrays.upper.copy()

    @property
    def last_update_t(self) -> float | None:
        """Time [s] of the last update of the estimate (the last measured sample), None before
        the first."""
        clock = self.arrays.clock[0]
        return float(clock["last_update_t"]) if clock["has_update"] else None

    @property
    def offered_count(self) -> int:
        """Points offered to the information: accepted windows and absolute points."""
        return int(self.arrays.clock[0]["offers"])

    @property
    def last_window(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """``(status, W_i, X_i)`` of the window formed at the last sample (copies; status
        ``WINDOW_ACCEPTED`` or ``WINDOW_REJECTED``), None if none was formed."""
        status = int(self.arrays.clock[0]["window_status"])
        if status == WINDOW_NONE:
            return None
        return status, self.arrays.scratch_window_W.copy(), self.arrays.scratch_window_X.copy()

    @property
    def window_samples(self) -> list[Sample]:
        """The samples of the current window, oldest first (copies)."""
        ring, (start, length) = self.arrays.ring, self.arrays.window_span
        m, p = self.dim, self.n_params
        rows = ring[(int(start) + np.arange(int(length))) % ring.shape[0]]
        return [Sample(float(r[0]), r[1 : 1 + m].copy(), r[1 + m :].reshape(m, p).copy())
                for r in rows]  # fmt: skip

    @property
    def last_window_t(self) -> float:
        """End time [s] of the last window formed (``-inf`` before the first)."""
        return float(self.arrays.window_last_t[0])

    # ------------------------------------------------------------------ stepping
    def observe(self, t: float, Y: np.ndarray, x_net: np.ndarray) -> None:
        """Take one measured sample without a controller in the loop (no tracking term).

        Args:
            t: Time [s], increasing.
            Y: Position regressor ``Y(q)`` (m, p).
            x_net: ``x - c(q)`` (m,) [m].

        Raises:
            InvalidArgument: Time not after the last sample's, non-finite values or wrong
                shapes (the estimator is left as it was).
        """
        t = float(t)
        clock = self.arrays.clock[0]
        if not np.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        if clock["has_update"] and not t > float(clock["last_update_t"]) + TIME_TOLERANCE:
            raise InvalidArgument("t", f"time must increase: {t} after {clock['last_update_t']}")
        Y = np.ascontiguousarray(Y, dtype=float)
        x_net = np.ascontiguousarray(x_net, dtype=float)
        if Y.shape != (self.dim, self.n_params) or x_net.shape != (self.dim,):
            raise InvalidArgument(
                "Y", f"expected ({self.dim}, {self.n_params}) and ({self.dim},), "
                f"got {Y.shape} and {x_net.shape}",
            )  # fmt: skip
        if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(x_net))):
            raise InvalidArgument("x_net", "non-finite sample (skip missing measurements)")
        while estimator_observe(self.struct, t, x_net, Y) == NEED_GROW:
            self.grow_ring()

    def observe_many(
        self,
        t: np.ndarray,
        Y: np.ndarray,
        x_net: np.ndarray,
        measured: np.ndarray,
        first: int,
        last: int,
        windows: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        """:meth:`observe` on samples ``first`` to ``last - 1`` of arrays ``t`` (K,), ``Y``
        (K, m, p), ``x_net`` (K, m), in one compiled loop
        (:func:`adaptkin._kernels.estimator.estimator_observe_many`); samples whose
        ``measured`` is False are skipped. The caller has checked the values (finite, times
        increasing). ``windows = (status, start_t, norm)`` (K,) receive, per sample, the
        window formed there: ``WINDOW_*`` status, start time [s] and ``||W_i||_F``."""
        status, start_t, norm = windows
        k = first
        while k < last:
            k = estimator_observe_many(
                self.struct, t, x_net, Y, measured, k, last, status, start_t, norm
            )
            if k < last:
                self.grow_ring()


def _stack_arrays(a: EstimatorArrays) -> dict[str, np.ndarray]:
    return {
        "W": a.stack_W, "X": a.stack_X, "times": a.stack_t, "gram": a.stack_gram,
        "moment": a.stack_moment, "S": a.S, "b": a.b, "v": a.bound_v, "wv2": a.bound_wv2,
        "sf": a.stack_eig, "si": a.stack_counts, "work": a.scratch_stack,
    }  # fmt: skip


def _sum_arrays(a: EstimatorArrays) -> dict[str, np.ndarray]:
    return {"S": a.S, "b": a.b, "sf": a.stack_eig, "si": a.stack_counts}
