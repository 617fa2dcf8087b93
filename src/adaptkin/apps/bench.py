r"""Benchmarks of the control loop: step cost, its parts, simulation throughput, peak memory.

``adaptkin bench`` runs the cases of :data:`adaptkin.arms.cases.CASES` and reports, per case:

* ``step_us_median`` / ``step_us_p99``: wall time of :meth:`AdaptiveController.step` [us]
  (history-stack update included), timed with ``time.perf_counter_ns`` around each call inside a
  normal :meth:`Experiment.run`, after a warm-up (:mod:`adaptkin.apps.bench_timing`); the best
  of :data:`REPEATS` runs by median (other processes only ever add time; every run's median is
  kept in the JSON);
* ``step_cpu_us_median`` / ``step_cpu_us_p99``: the same steps' CPU time
  (``time.thread_time_ns``): without the time the process waited for a core, which on a shared
  machine sets the wall-clock p99 (a 4 ms time slice once the load average passes the cores);
* the step's parts [us, means per step, so that they add up], on a replay of the same
  measurements through a fresh controller whose sub-kernels are called and timed one by one
  (:mod:`adaptkin.apps.bench_parts`): ``pinocchio_us``, ``validate_us``, ``regressor_us``,
  ``stack_us`` (window, gate and information offers, averaged over all steps), ``update_us``
  (implicit step of law (11)) and ``solve_us`` (errors and law (6)); ``other_us`` is the rest of
  the step: shape checks in Python, the call into the kernel, the returned copy;
* ``floor_in_run_us``: the Pinocchio calls any implementation must make per step,
  ``computeJointJacobians + updateFramePlacement + getFrameJacobian`` [us, median], timed inside
  a normal run where the step is timed (:func:`~adaptkin.apps.bench_timing.floor_in_run_ns`:
  same caches as the step); ``step_over_floor`` is the step's median over it. ``floor_us`` times
  the same calls in a tight loop over the run's configurations (warm caches, the lower figure)
  and ``step_over_floor_tight_loop`` the step over that;
* ``sim_20s_wall_s``: wall time of a 20 s run at 1 kHz, recording into a :class:`RunResult` [s];
* ``peak_rss_mb``: peak resident memory of a 60 s run at 1 kHz with full logging, measured in a
  fresh subprocess; ``run_rss_mb`` what the run adds to the peak of the build, and
  ``run_alloc_peak_mb`` the peak of the run's own allocations (``tracemalloc``) [MB].

Timing is wall time on whatever machine runs it; nothing here is asserted by the tests.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.apps.bench_parts import replay_parts
from adaptkin.apps.bench_timing import floor_in_run_ns, floor_ns, stats_us, time_steps
from adaptkin.arms.cases import CASES, BenchCase, build_case
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.geometric_experiment import GeometricExperiment

#: Timed runs per case (the one with the lowest median step is reported).
REPEATS = 3


# ------------------------------------------------------------------------------------ memory
def memory_probe(name: str, duration: float) -> dict[str, float]:
    """Build case ``name``, run it for ``duration`` s at 1 kHz; peak memory [MB].

    Meant to run in a fresh process (``python -m adaptkin.apps.bench --memory-probe NAME
    DURATION``):
    ``ru_maxrss`` is the process's peak resident memory (imports and the build included, which
    can exceed the run's own needs); ``tracemalloc`` gives the peak of what the run itself
    allocates (numpy arrays included), at the price of a slower run.
    """
    import tracemalloc

    case = build_case(name, duration=duration)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tracemalloc.start()
    result = case.experiment.run()
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {
        "rss_before_mb": before,
        "peak_rss_mb": after,
        "run_alloc_peak_mb": traced_peak / 2**20,
        "samples": float(result.t.size),
    }


def measure_memory(name: str, duration: float) -> dict[str, float]:
    """Run :func:`memory_probe` in a subprocess of the same interpreter and code."""
    source = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = source + os.pathsep + env.get("PYTHONPATH", "")
    command = [sys.executable, "-m", "adaptkin.apps.bench", "--memory-probe", name, str(duration)]
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"memory probe failed: {done.stderr.strip()[-500:]}")
    probe = json.loads(done.stdout.strip().splitlines()[-1])
    return {
        "peak_rss_mb": probe["peak_rss_mb"],
        "run_rss_mb": probe["peak_rss_mb"] - probe["rss_before_mb"],
        "run_alloc_peak_mb": probe["run_alloc_peak_mb"],
        "memory_run_s": duration,
    }


# ------------------------------------------------------------------------------------ driver
def machine() -> dict[str, Any]:
    """The machine and library versions the figures were measured with."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info: dict[str, Any] = {
        "cpu": cpu,
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
        "load_average": list(os.getloadavg()),
    }
    try:
        from threadpoolctl import threadpool_info

        info["blas"] = [
            {k: pool.get(k) for k in ("internal_api", "version", "architecture", "num_threads")}
            for pool in threadpool_info()
        ]
    except ImportError:
        info["blas"] = "threadpoolctl not installed"
    return info


def bench_case(name: str, quick: bool = False, memory: bool = True) -> dict[str, Any]:
    """All figures of one case (see the module docstring for the keys)."""
    step_duration, warmup = (1.5, 0.5) if quick else (10.0, 1.0)
    case = build_case(name, duration=step_duration)
    experiment = case.experiment
    dataclasses.replace(experiment, duration=warmup).run()  # warm caches and lazy imports
    # best of `repeats` runs (by median): other processes on the machine only ever add time
    trials = [time_steps(experiment, warmup) for _ in range(1 if quick else REPEATS)]
    medians = [stats_us(trial[0])[0] for trial in trials]
    times, inputs, cpu_times = trials[int(np.argmin(medians))]
    median, p99 = stats_us(times)
    cpu_median, cpu_p99 = stats_us(cpu_times)
    cpu = {"step_cpu_us_median": cpu_median, "step_cpu_us_p99": cpu_p99}
    if isinstance(experiment, GeometricExperiment):
        return {**_geometric_row(case, times, medians, quick, memory), **cpu}
    skip = int(round(warmup * experiment.rate))
    floor_samples = floor_ns(experiment, [args[1] for args in inputs[skip:]])
    floor = stats_us(floor_samples)[0]
    floor_mean = float(floor_samples.mean() / 1e3)
    # the same calls inside a run (best of the repeats by median, as the step)
    floor_runs = [floor_in_run_ns(experiment, warmup) for _ in range(1 if quick else REPEATS)]
    floor_in_run = min(stats_us(times_ns)[0] for times_ns in floor_runs)
    parts = replay_parts(experiment, inputs, warmup)
    sim_duration = 2.0 if quick else 20.0
    sim_case = build_case(name, duration=sim_duration)
    start = time.perf_counter()
    sim_case.experiment.run()
    wall = time.perf_counter() - start
    row: dict[str, Any] = {
        "case": name,
        "description": case.description,
        "n_params": len(experiment.parameters),
        "params": experiment.parameters.names,
        "step_us_median": median,
        "step_us_p99": p99,
        **cpu,
        "floor_us": floor,
        "floor_in_run_us": floor_in_run,
        "step_over_floor": median / floor_in_run,
        "step_over_floor_tight_loop": median / floor,
        "floor_us_mean": floor_mean,
        **parts,
        # shape checks in Python, the call into the kernel, the returned copy
        "other_us": parts["replay_step_us"] - parts["pinocchio_us"] - parts["kernel_us"],
        "steps_timed": int(times.size),
        "step_us_median_of_each_run": medians,
        "sim_20s_wall_s": wall * (20.0 / sim_duration),
        "sim_wall_extrapolated": quick,
        "quick": quick,
    }
    if memory:
        row.update(measure_memory(name, 3.0 if quick else 60.0))
    return row


def _geometric_row(
    case: BenchCase, times: np.ndarray, medians: list[float], quick: bool, memory: bool
) -> dict[str, Any]:
    """The figures of a full-model case: the step and the simulation (no Pinocchio floor or
    parts: the step is one Pinocchio pass and one compiled call, plus the spread rebuilds)."""
    median, p99 = stats_us(times)
    experiment = case.experiment
    assert isinstance(experiment, GeometricExperiment)
    sim_duration = 2.0 if quick else 20.0
    sim_case = build_case(case.name, duration=sim_duration)
    start = time.perf_counter()
    sim_case.experiment.run()
    wall = time.perf_counter() - start
    row: dict[str, Any] = {
        "case": case.name,
        "description": case.description,
        "n_params": experiment.geometry.size,
        "n_estimated": len(experiment.columns),
        "params": experiment.geometry.names,
        "step_us_median": median,
        "step_us_p99": p99,
        "step_us_max": float(np.max(times) / 1e3),
        "steps_timed": int(times.size),
        "step_us_median_of_each_run": medians,
        "sim_20s_wall_s": wall * (20.0 / sim_duration),
        "sim_wall_extrapolated": quick,
        "quick": quick,
    }
    if memory:
        row.update(measure_memory(case.name, 3.0 if quick else 60.0))
    return row


def run_bench(
    cases: list[str] | None = None,
    quick: bool = False,
    memory: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Benchmark ``cases`` (default: all of :data:`CASES`); one dict per case. ``progress`` is
    told each case (``"2/6 ur5_pose6"``) before it starts."""
    names = list(CASES) if cases is None else cases
    for name in names:
        if name not in CASES:
            raise InvalidArgument("case", f"unknown case {name!r}; valid: {', '.join(CASES)}")
    info = machine()
    rows = []
    for k, name in enumerate(names, start=1):
        if progress is not None:
            progress(f"{k}/{len(names)} {name}" + (" (and its memory probe)" if memory else ""))
        row = bench_case(name, quick=quick, memory=memory)
        row["machine"] = info
        rows.append(row)
    return rows


#: Rows of the tables: (title, key, format); times in [us] unless marked.
COLUMNS = [
    ("case", "case", "{}"),
    ("step median", "step_us_median", "{:.1f}"),
    ("step p99", "step_us_p99", "{:.1f}"),
    ("step CPU time median", "step_cpu_us_median", "{:.1f}"),
    ("step CPU time p99", "step_cpu_us_p99", "{:.1f}"),
    ("Pinocchio floor, in the run", "floor_in_run_us", "{:.2f}"),
    ("step / floor in the run [x]", "step_over_floor", "{:.1f}"),
    ("Pinocchio floor, tight loop", "floor_us", "{:.2f}"),
    ("step / tight-loop floor [x]", "step_over_floor_tight_loop", "{:.1f}"),
    ("mean step, parts timed", "replay_step_us", "{:.1f}"),
    ("  part: Pinocchio calls", "pinocchio_us", "{:.2f}"),
    ("  part: validation (kernel)", "validate_us", "{:.2f}"),
    ("  part: regressor (kernel)", "regressor_us", "{:.2f}"),
    ("  part: window + stack (kernel)", "stack_us", "{:.2f}"),
    ("  part: update, law 11 (kernel)", "update_us", "{:.2f}"),
    ("  part: error + law 6 (kernel)", "solve_us", "{:.2f}"),
    ("  part: other (checks, call)", "other_us", "{:.2f}"),
    ("stack offer median", "stack_offer_us_median", "{:.1f}"),
    ("stack offer p99", "stack_offer_us_p99", "{:.1f}"),
    ("20 s sim at 1 kHz [s]", "sim_20s_wall_s", "{:.2f}"),
    ("peak RSS [MB]", "peak_rss_mb", "{:.0f}"),
    ("RSS added by the run [MB]", "run_rss_mb", "{:.1f}"),
    ("run's peak allocations [MB]", "run_alloc_peak_mb", "{:.1f}"),
]


def _caption(rows: list[dict[str, Any]]) -> str:
    info = rows[0]["machine"]
    return (
        f"{info['cpu']}, {info['nproc']} cores; python {info['python']}, numpy "
        f"{info['numpy']}, pinocchio {info['pinocchio']}; OPENBLAS_CORETYPE="
        f"{info['OPENBLAS_CORETYPE']}; load average "
        + ", ".join(f"{v:.2f}" for v in info["load_average"])
        + ("; quick runs" if rows[0]["quick"] else "")
    )


def bench_table(rows: list[dict[str, Any]]) -> Any:
    """A rich table of :func:`run_bench` rows (times in [us] unless marked)."""
    from rich.table import Table

    table = Table(title="adaptkin bench (medians; p99 where marked)")
    table.add_column("figure [us unless marked]", overflow="fold")
    for row in rows:
        table.add_column(row["case"], justify="right", overflow="fold")
    for title, key, fmt in COLUMNS[1:]:
        table.add_row(title, *(fmt.format(row[key]) if key in row else "-" for row in rows))
    if rows:
        table.caption = _caption(rows)
    return table


def bench_markdown(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`bench_table` as Markdown, with the machine below it."""
    lines = [
        "| figure [us unless marked] | " + " | ".join(f"`{row['case']}`" for row in rows) + " |",
        "|---|" + "---:|" * len(rows),
    ]
    for title, key, fmt in COLUMNS[1:]:
        cells = (fmt.format(row[key]) if key in row else "-" for row in rows)
        lines.append(f"| {title.strip()} | " + " | ".join(cells) + " |")
    if rows:
        lines += ["", _caption(rows)]
    return "\n".join(lines) + "\n"


def _main(argv: list[str]) -> None:
    if len(argv) == 3 and argv[0] == "--memory-probe":
        print(json.dumps(memory_probe(argv[1], float(argv[2]))))
        return
    raise SystemExit("usage: python -m adaptkin.apps.bench --memory-probe CASE DURATION")


if __name__ == "__main__":
    _main(sys.argv[1:])
