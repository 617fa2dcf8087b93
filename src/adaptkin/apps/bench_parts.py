r"""The parts of a control step, read from the compiled kernel's cycle counters.

:func:`replay_parts` replays recorded step inputs through a fresh controller and reports the
step's parts [us, means per step, so that they add up]: ``pinocchio_us`` (the step's Pinocchio
calls, timed from Python), and the kernel's ``regressor_us``, ``stack_us`` (window and stack
offers), ``update_us`` (implicit step of law (11)) and ``solve_us`` (error and law (6)), read
from its cycle counters (``PR_*`` slots of :mod:`adaptkin._kernels.step`); :func:`cycles_per_us`
converts cycles to [us].
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit

from adaptkin._kernels.step import PR_COMMAND, PR_REGRESSOR, PR_STACK, PR_TOTAL, PR_UPDATE, cycles
from adaptkin.apps.bench_timing import stats_us
from adaptkin.sim.experiment import Experiment

__all__ = ["cycles_per_us", "replay_parts"]


@njit(cache=True)
def _read_cycles() -> int:
    return int(cycles())


def cycles_per_us(duration: float = 0.05) -> float:
    """Rate of the processor's cycle counter (the kernel's part timer) [cycles/us], measured
    against ``time.perf_counter_ns`` over ``duration`` [s]."""
    _read_cycles()
    start_ns, start_cycles = time.perf_counter_ns(), _read_cycles()
    while time.perf_counter_ns() - start_ns < duration * 1e9:
        pass
    stop_cycles, stop_ns = _read_cycles(), time.perf_counter_ns()
    return (stop_cycles - start_cycles) / ((stop_ns - start_ns) / 1e3)


def replay_parts(
    experiment: Experiment,
    inputs: list[tuple[Any, ...]],
    warmup: float,
) -> dict[str, float]:
    """Replay recorded step inputs through a fresh controller and split each step into parts.

    Returns means per step [us] (so that they add up) of: ``pinocchio_us`` (the Pinocchio calls
    the step makes, :meth:`KinematicRegressor.pinocchio_pass`, timed on the same configurations
    after the replay), the compiled kernel's parts
    ``regressor_us``, ``stack_us`` (window and stack offers), ``update_us`` (law (11)) and
    ``solve_us`` (error and law (6): orientation error, smallest singular value, solve), read
    from its cycle counters; ``kernel_us`` the kernel's whole time; and the timed step
    ``replay_step_us``. ``stack_offer_us_median`` / ``_p99``: the window-and-stack part of the
    steps that offered a point.
    """
    controller = experiment.controller()
    rate = cycles_per_us()
    prof = controller._views["prof"]
    clock = time.perf_counter_ns
    step_times, stack_cycles, offered = [], [], []
    for args in inputs:
        before_stack, before_offers = prof[PR_STACK], controller.offered_count
        start = clock()
        controller.step(*args)
        step_times.append(clock() - start)
        stack_cycles.append(prof[PR_STACK] - before_stack)
        offered.append(controller.offered_count > before_offers)
        if len(step_times) == int(round(warmup * experiment.rate)):
            prof[:] = 0.0  # count the parts after the warm-up only
    skip = int(round(warmup * experiment.rate))
    steps = max(1, len(step_times) - skip)
    pinocchio_pass = controller.regressor.pinocchio_pass
    pinocchio = []
    for args in inputs[skip:]:
        q_full = controller.configuration(args[1])
        start = clock()
        pinocchio_pass(q_full)
        pinocchio.append(clock() - start)
    out = {"pinocchio_us": float(np.mean(pinocchio) / 1e3) if pinocchio else 0.0}
    for key, index in (
        ("regressor_us", PR_REGRESSOR),
        ("stack_us", PR_STACK),
        ("update_us", PR_UPDATE),
        ("solve_us", PR_COMMAND),
        ("kernel_us", PR_TOTAL),
    ):
        out[key] = float(prof[index] / steps / rate)
    offer_us = np.array(stack_cycles[skip:])[np.array(offered[skip:], dtype=bool)] / rate
    out["stack_offer_us_median"], out["stack_offer_us_p99"] = stats_us(offer_us * 1e3)
    out["replay_step_us"] = float(np.mean(step_times[skip:]) / 1e3)
    out["cycles_per_us"] = rate
    return out
