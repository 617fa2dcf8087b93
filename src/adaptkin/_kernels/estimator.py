r"""The estimator's step: window -> gate -> information -> update law (11) -> projection.

:func:`estimator_observe` takes one measured sample ``(t, x_net, Y)`` (``x_net = x - c(q)`` on
the task rows [m], ``Y = Y(q)`` the position regressor) and the estimator's state
(:class:`adaptkin._kernels.state.EstimatorState`). In order:

1. **Window** (12)-(13): the sample enters the ring; when a window ending at ``t`` is due,
   ``W_i = Y(t_i) - Y(t_i - dt_w)``, ``X_i = x_net(t_i) - x_net(t_i - dt_w)``
   (:func:`adaptkin._kernels.windows.window_push`).
2. **Pending absolute point**: the end sample of the previous accepted window,
   ``(Y(q_i), x_net_i)``, is offered first (when ``absolute_points``), so that no sample pays
   two offers.
3. **Gate**: the window's residual ``||X_i - W_i phihat||`` against the running median
   (:func:`adaptkin._kernels.gate.gate_accept`), when on.
4. **Information**: the accepted window is offered to the history stack (singular-value
   maximisation) or the information sum (:mod:`adaptkin._kernels.information`).
5. **Update law (11)**, stepped implicitly over ``h = t - t_last_update`` with the tracking term
   ``(tracking_W, tracking_e)`` of the state (zero without a controller):
   ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``
   (:func:`adaptkin._kernels.update.implicit_update`);
6. **Projection** onto ``[lower, upper]`` (footnote 3).

It is the one estimator: the controller's step (:mod:`adaptkin._kernels.step`) and log
identification (:class:`adaptkin.estimation.estimator.Estimator`) both call it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .gate import gate_accept
from .information import stack_consider, sum_consider
from .state import WINDOW_ACCEPTED, WINDOW_NONE, WINDOW_REJECTED
from .update import implicit_update
from .windows import DUE, GROW, window_push

#: :func:`estimator_observe` results: the sample was taken; the ring is full (nothing changed:
#: grow ``ring`` and call again).
OBSERVED, NEED_GROW = 0, -1


@njit(cache=True)
def _offer(s, W: np.ndarray, X: np.ndarray, t: float) -> None:  # type: ignore[no-untyped-def]
    """Offer the point ``(W, X)`` to the information (stack or sum)."""
    config = s.config[0]
    if config.information_sum == 1:
        sum_consider(s.S, s.b, s.stack_counts, W, X, config.min_excitation2, s.rows)
    else:
        stack_consider(
            s.stack_W, s.stack_X, s.stack_t, s.stack_gram, s.stack_moment, s.S, s.b, s.bound_v,
            s.bound_wv2, s.stack_eig, s.stack_counts, W, X, t, config.min_excitation2,
            s.scratch_stack, s.rows,
        )  # fmt: skip


@njit(cache=True)
def estimator_observe(s, t: float, x_net: np.ndarray, Y: np.ndarray) -> int:  # type: ignore[no-untyped-def]  # noqa: E501
    """One measured sample (see the module docstring): :func:`estimator_record` (steps 1-4),
    then :func:`estimator_update` (steps 5-6). Returns :data:`OBSERVED` or :data:`NEED_GROW`."""
    if estimator_record(s, t, x_net, Y) == NEED_GROW:
        return NEED_GROW
    estimator_update(s, t)
    return OBSERVED


@njit(cache=True)
def estimator_record(s, t: float, x_net: np.ndarray, Y: np.ndarray) -> int:  # type: ignore[no-untyped-def]  # noqa: E501
    """Steps 1-4: the sample into the window ring, the pending absolute point and a due window
    (through the gate) into the information. Returns :data:`OBSERVED` or :data:`NEED_GROW`
    (nothing changed). ``clock.window_status`` says what happened to the window,
    ``scratch_window_W`` / ``scratch_window_X`` hold it when one was formed."""
    config = s.config[0]
    clock = s.clock[0]
    ring = s.ring
    status = window_push(
        ring, s.window_span, s.window_last_t, t, x_net, Y, config.window, config.record_interval,
        config.max_window_ratio,
    )  # fmt: skip
    if status == GROW:
        return NEED_GROW
    m, p = Y.shape
    if clock.pending == 1:
        clock.pending = 0
        clock.offers += 1
        _offer(s, s.pending_Y, s.pending_x, clock.pending_t)
    clock.window_status = WINDOW_NONE
    phi = s.phi
    if status == DUE:
        capacity = ring.shape[0]
        start = s.window_span[0]
        end = (start + s.window_span[1] - 1) % capacity
        W = s.scratch_window_W
        X = s.scratch_window_X
        k = 1 + m
        for r in range(m):
            X[r] = ring[end, 1 + r] - ring[start, 1 + r]
            for col in range(p):
                W[r, col] = ring[end, k] - ring[start, k]
                k += 1
        accepted = True
        if config.gate_on == 1:
            res2 = 0.0
            for r in range(m):
                value = X[r]
                for col in range(p):
                    value -= W[r, col] * phi[col]
                res2 += value * value
            accepted = gate_accept(
                s.gate_residuals, s.gate_counts, config.gate_ratio, config.gate_warmup,
                config.gate_floor, math.sqrt(res2),
            )  # fmt: skip
        clock.window_status = WINDOW_ACCEPTED if accepted else WINDOW_REJECTED
        if accepted:
            clock.offers += 1
            _offer(s, W, X, t)
            if config.absolute_points == 1:
                # the window's end sample, offered at the next sample (step 2)
                k = 1 + m
                pending_x, pending_Y = s.pending_x, s.pending_Y
                for r in range(m):
                    pending_x[r] = ring[end, 1 + r]
                    for col in range(p):
                        pending_Y[r, col] = ring[end, k]
                        k += 1
                clock.pending_t = ring[end, 0]
                clock.pending = 1
    return OBSERVED


@njit(cache=True)
def estimator_update(s, t: float) -> None:  # type: ignore[no-untyped-def]
    """Steps 5-6: update law (11) stepped implicitly from the last update to ``t``, then the
    projection (the first sample only sets the time). Skipped while less than
    ``update_interval`` has passed since the last update (the information still grows)."""
    config = s.config[0]
    clock = s.clock[0]
    phi = s.phi
    p = phi.shape[0]
    if clock.has_update == 1 and t - clock.last_update_t < config.update_interval:
        return  # the next update steps over the whole interval
    if clock.has_update == 1:
        out = s.scratch_phi
        implicit_update(
            s.op_A, s.op_c, s.op_G, s.op_h, s.op_key, s.gamma, config.learning_gain, phi,
            t - clock.last_update_t, s.tracking_W, s.tracking_e, s.S, s.b, s.stack_counts[1],
            s.scratch_lhs, s.scratch_spd, s.scratch_lu, s.scratch_pivots, s.scratch_column,
            s.scratch_wte, s.scratch_rhs, out,
        )  # fmt: skip
        lower, upper = s.lower, s.upper
        for k in range(p):  # projection onto the bounds (footnote 3)
            phi[k] = min(max(out[k], lower[k]), upper[k])
    clock.last_update_t = t
    clock.has_update = 1


@njit(cache=True)
def estimator_observe_many(  # type: ignore[no-untyped-def]
    s,
    t: np.ndarray,
    x_net: np.ndarray,
    Y: np.ndarray,
    measured: np.ndarray,
    first: int,
    last: int,
    window_status: np.ndarray,
    window_start_t: np.ndarray,
    window_norm: np.ndarray,
) -> int:
    """:func:`estimator_observe` on samples ``first`` to ``last - 1`` of a log (those with
    ``measured`` set; the others are skipped, as missing measurements are). Per sample it writes
    the window's ``window_status`` (``WINDOW_*``), start time [s] and ``||W_i||_F`` (when one
    formed). Returns ``last``, or the index of a sample that needs a grown ring (nothing
    changed for it: grow ``ring``, call again from there)."""
    m, p = Y.shape[1], Y.shape[2]
    for k in range(first, last):
        window_status[k] = WINDOW_NONE
        if not measured[k]:
            continue
        if estimator_record(s, t[k], x_net[k], Y[k]) == NEED_GROW:
            return k
        estimator_update(s, t[k])
        status = s.clock[0].window_status
        window_status[k] = status
        if status != WINDOW_NONE:
            window_start_t[k] = s.ring[s.window_span[0], 0]
            total = 0.0
            W = s.scratch_window_W
            for r in range(m):
                for c in range(p):
                    total += W[r, c] * W[r, c]
            window_norm[k] = math.sqrt(total)
    return last
