r"""Wall-clock timing of the control step and of the Pinocchio floor, inside and outside a run.

* :func:`time_steps`: ``time.perf_counter_ns`` around each :meth:`AdaptiveController.step` of a
  normal :meth:`Experiment.run` [ns], with the step's arguments recorded for replays;
* :func:`floor_in_run_ns`: the Pinocchio calls any implementation must make per step,
  ``computeJointJacobians + updateFramePlacement + getFrameJacobian``, timed inside a normal run
  just before each step (same caches as the step) [ns];
* :func:`floor_ns`: the same calls in a tight loop over given configurations (warm caches) [ns];
* :func:`stats_us`: median and 99th percentile of such samples [us].
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.control.controller import AdaptiveController
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.geometric_experiment import GeometricExperiment

__all__ = ["floor_in_run_ns", "floor_ns", "stats_us", "time_steps"]


def stats_us(samples_ns: list[int] | np.ndarray) -> tuple[float, float]:
    """(median, 99th percentile) of nanosecond samples, in [us]."""
    array = np.asarray(samples_ns, dtype=float) / 1e3
    if array.size == 0:
        return float("nan"), float("nan")
    return float(np.median(array)), float(np.percentile(array, 99))


def _with_controller(experiment: Any, make: Callable[[], Any]) -> Any:
    """A copy of ``experiment`` whose ``run`` uses the controller ``make()`` returns."""
    twin = dataclasses.replace(experiment)
    twin.controller = make  # type: ignore[method-assign]
    return twin


def time_steps(
    experiment: Experiment | GeometricExperiment, warmup: float
) -> tuple[np.ndarray, list[tuple[Any, ...]], np.ndarray]:
    """Run ``experiment`` timing each ``controller.step``; return times [ns] after ``warmup`` [s],
    the step arguments ``(t, q, x, x_desired, xd_dot, ...)`` of the whole run (copies, for
    replays) and each step's CPU time [ns] (``time.thread_time_ns`` around the wall-clock
    timing: what the step computed, without the time the process waited for a core, which on
    a loaded machine sets the wall-clock p99; it includes the clock reads, about 1 us). Works
    for the translation-only and the full-model experiments alike."""
    times: list[int] = []
    cpu_times: list[int] = []
    inputs: list[tuple[Any, ...]] = []
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns

    def make() -> AdaptiveController | GeometricController:
        controller = experiment.controller()
        step = controller.step

        def timed(t: float, *args: Any) -> np.ndarray:
            cpu_start = cpu_clock()
            start = clock()
            tau = step(t, *args)
            times.append(clock() - start)
            cpu_times.append(cpu_clock() - cpu_start)
            inputs.append((t, *(None if a is None else np.array(a) for a in args)))
            return tau

        controller.step = timed  # type: ignore[method-assign,assignment]
        return controller

    _with_controller(experiment, make).run()
    skip = int(round(warmup * experiment.rate))
    return np.array(times[skip:]), inputs, np.array(cpu_times[skip:])


def floor_in_run_ns(experiment: Experiment, warmup: float) -> np.ndarray:
    """The floor calls (as :func:`floor_ns`) timed inside a normal run, where the step would be
    timed: just before each (untimed) ``controller.step``, on a separate ``Data``, so that they
    meet the caches the step meets after the simulation's own work [ns, after ``warmup``]."""
    model = experiment.nominal.model
    data = model.createData()
    frame = experiment.task.frame_id
    world = pin.LOCAL_WORLD_ALIGNED
    clock = time.perf_counter_ns
    times: list[int] = []

    def make() -> AdaptiveController | GeometricController:
        controller = experiment.controller()
        step = controller.step
        configuration = controller.configuration

        def timed(t: float, q: Any, *args: Any) -> np.ndarray:
            q_full = configuration(q)
            start = clock()
            pin.computeJointJacobians(model, data, q_full)
            pin.updateFramePlacement(model, data, frame)
            pin.getFrameJacobian(model, data, frame, world)
            times.append(clock() - start)
            return step(t, q, *args)

        controller.step = timed  # type: ignore[method-assign,assignment]
        return controller

    _with_controller(experiment, make).run()
    return np.array(times[int(round(warmup * experiment.rate)) :])


def floor_ns(experiment: Experiment, configurations: list[np.ndarray]) -> np.ndarray:
    """Per-configuration time [ns] of the Pinocchio calls any implementation must make:
    ``computeJointJacobians``, ``updateFramePlacement``, ``getFrameJacobian``."""
    model = experiment.nominal.model
    data = model.createData()
    frame = experiment.task.frame_id
    world = pin.LOCAL_WORLD_ALIGNED
    clock = time.perf_counter_ns
    out = np.empty(len(configurations), dtype=np.int64)
    for k, q in enumerate(configurations):
        start = clock()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, frame)
        pin.getFrameJacobian(model, data, frame, world)
        out[k] = clock() - start
    return out
