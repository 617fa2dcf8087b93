r"""The parts of a control step, timed from outside the compiled step.

The production step (:func:`adaptkin._kernels.step.controller_step`) reads no clock. To split its
cost, :func:`replay_parts` replays recorded step inputs through a fresh controller, calling the
step's own sub-kernels one by one from Python, in the order ``controller_step`` calls them, with
a ``time.perf_counter_ns`` around each. Each such call pays numba's dispatch, which the fused
step does not: :func:`call_overhead_ns` measures it on an empty kernel taking the same state,
and it is subtracted from each part. The replay must end in the same estimate as the recorded
run's controller (checked), so the parts time the same work.

Parts [us, means per step, so that they add up]: ``pinocchio_us`` (the Pinocchio pass),
``validate_us``, ``regressor_us``, ``stack_us`` (window ring, gate, information offers:
:func:`~adaptkin._kernels.estimator.estimator_record`), ``update_us`` (law (11) and projection:
:func:`~adaptkin._kernels.estimator.estimator_update`), ``solve_us`` (errors, law (6), tracking
term); ``kernel_us`` their kernel sum; ``replay_step_us`` the mean of the whole step
(:meth:`AdaptiveController.step`) on the same inputs. ``stack_offer_us_median`` / ``_p99``:
the ``stack`` part of the steps that offered a point.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit

from adaptkin._kernels import step as K
from adaptkin._kernels.estimator import NEED_GROW, estimator_record, estimator_update
from adaptkin.apps.bench_timing import stats_us
from adaptkin.sim.experiment import Experiment

__all__ = ["call_overhead_ns", "replay_parts"]


@njit(cache=True)
def _empty(s, t, x, y) -> int:  # type: ignore[no-untyped-def]
    return 0


def call_overhead_ns(state: Any, x: np.ndarray, calls: int = 20000) -> float:
    """Median cost [ns] of calling a compiled kernel that does nothing with ``state``."""
    _empty(state, 0.0, x, x)
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for k in range(calls):
        start = clock()
        _empty(state, 0.0, x, x)
        samples[k] = clock() - start
    return float(np.median(samples))


def replay_parts(
    experiment: Experiment, inputs: list[tuple[Any, ...]], warmup: float
) -> dict[str, float]:
    """Replay ``inputs`` (the arguments of every ``controller.step`` of a run) part by part.

    Returns:
        Mean per step [us] of each part after ``warmup`` [s] (module docstring), the call
        overhead subtracted (``call_overhead_us``), and the stack-offer median and p99.

    Raises:
        RuntimeError: The part-by-part replay did not reach the recorded run's estimate.
    """
    controller = experiment.controller()
    reference = experiment.controller()
    arrays, state = controller.arrays, controller.kernel_state
    est = controller.estimator
    pinocchio_pass = controller.regressor.pinocchio_pass
    eye3 = np.eye(3)
    overhead = call_overhead_ns(state, arrays.tau)
    clock = time.perf_counter_ns
    names = ("pinocchio", "validate", "regressor", "stack", "update", "solve")
    times = {name: np.zeros(len(inputs)) for name in names}
    step_ns = np.zeros(len(inputs))
    offered = np.zeros(len(inputs), dtype=bool)
    for k, args in enumerate(inputs):
        start = clock()
        reference.step(*args)
        step_ns[k] = clock() - start
        t, q, x, xd, xd_dot = args[:5]
        R, R_d = (args[5], args[6]) if len(args) > 5 else (eye3, eye3)
        q_full = controller.configuration(q)
        x_m = np.full(arrays.tau.size, np.nan) if x is None else np.asarray(x, dtype=float)
        offers = controller.offered_count
        t0 = clock()
        pose, J6, Kr = pinocchio_pass(q_full)
        t1 = clock()
        status = K.step_validate(state, t, q_full, x_m, xd, xd_dot, R, R_d)
        t2 = clock()
        if status > K.OK_MISSING:
            raise RuntimeError(f"replayed input {k} is invalid (status {status})")
        missing = status == K.OK_MISSING
        K.step_regressor(state, J6, Kr, pose.homogeneous)
        t3 = clock()
        t_stack = t_update = 0
        if missing:
            t4 = clock()
            K.step_orientation(state, R, R_d)
            K.step_predicted_error(state, xd)
        else:
            K.step_net_measurement(state, x_m)
            t4 = clock()
            while estimator_record(est.struct, t, arrays.scratch_x_net, arrays.Y) == NEED_GROW:
                est.grow_ring()
                state = controller.rebuild_kernel_state()
                t4 = clock()
            t5 = clock()
            estimator_update(est.struct, t)
            t6 = clock()
            t_stack, t_update = t5 - t4, t6 - t5
            K.step_orientation(state, R, R_d)
            K.step_measured_error(state, xd)
        K.step_command(state, xd_dot)
        K.step_tracking_term(state, t, missing)
        t7 = clock()
        times["pinocchio"][k] = t1 - t0
        times["validate"][k] = t2 - t1 - overhead
        times["regressor"][k] = t3 - t2 - overhead
        times["stack"][k] = t_stack - (0 if missing else overhead)
        times["update"][k] = t_update - (0 if missing else overhead)
        # the error's kernels before the estimator, then orientation, error, law (6), W = B tau
        times["solve"][k] = (
            (t4 - t3) + (t7 - t4 - t_stack - t_update) - (4 if missing else 5) * overhead
        )
        offered[k] = controller.offered_count != offers
    if not np.array_equal(controller.phi_hat, reference.phi_hat):
        raise RuntimeError("the part-by-part replay did not reach the recorded estimate")
    skip = int(round(warmup * experiment.rate))
    out = {f"{name}_us": float(np.mean(times[name][skip:]) / 1e3) for name in names}
    out["kernel_us"] = sum(out[f"{name}_us"] for name in names[1:])
    out["call_overhead_us"] = overhead / 1e3
    out["replay_step_us"] = float(np.mean(step_ns[skip:]) / 1e3)
    offer_ns = times["stack"][skip:][offered[skip:]]
    out["stack_offer_us_median"], out["stack_offer_us_p99"] = stats_us(offer_ns)
    return out
