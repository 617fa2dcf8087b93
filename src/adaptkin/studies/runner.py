r"""Running a study on Dask (``dask.distributed``), or serially, into its Parquet table.

:func:`run_study` expands the spec into runs, skips those already in the table of ``out``
(:func:`pending_runs`), and runs the others as tasks of :func:`adaptkin.studies.run_one.run_one`
on a Dask cluster: by default a ``LocalCluster`` started here (one worker process per core, one
thread each, ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
``MKL_NUM_THREADS`` set to 1 in the workers, :data:`WORKER_ENV`), else the scheduler at
``scheduler`` or ``DASK_SCHEDULER_ADDRESS``. The workers receive :class:`RunSpec` records (catalogue
names, URDF paths, numbers), never models. A worker that dies has its runs rescheduled by Dask;
a run Dask gives up on (``KilledWorker``) becomes a row with that error. Rows go to the table as
they arrive (:class:`~adaptkin.studies.table.TableWriter`); an interrupted study started again
runs only what is missing.

Throughput figures of :class:`StudyOutcome`: ``runs_per_second`` = runs done / elapsed, from the
first submission to the last result (the cluster's start and the workers' warm-up, one short run
each, excluded), and the scheduler overhead per run = ``(elapsed * threads - sum of the runs'
wall_s) / runs``: the time a worker thread spent on anything but :func:`run_one` (scheduling,
transfer, the runner's bookkeeping, idle threads at the end), per run.

Dask is imported in the functions that need it
(:func:`~adaptkin.studies.extras.require_distributed`).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from adaptkin.exceptions import InvalidArgument
from adaptkin.studies.extras import require_distributed
from adaptkin.studies.run_one import empty_row, run_one
from adaptkin.studies.run_spec import RunSpec
from adaptkin.studies.spec import StudySpec
from adaptkin.studies.table import TableWriter, done_ids

__all__ = [
    "WORKER_ENV",
    "StudyOutcome",
    "StudyProgress",
    "connect",
    "pending_runs",
    "prepare_folder",
    "run_study",
    "warm_up",
]

#: Environment of the workers of the LocalCluster: one thread for numba and BLAS.
WORKER_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


@dataclass(frozen=True)
class StudyProgress:
    """Where a running study is: runs ``done`` (``failed`` of them) of ``total`` to run."""

    total: int
    done: int
    failed: int
    elapsed: float

    @property
    def rate(self) -> float:
        """Runs per second so far."""
        return self.done / self.elapsed if self.elapsed > 0 else 0.0

    @property
    def eta(self) -> float:
        """Seconds left at the rate so far (NaN before the first run)."""
        return (self.total - self.done) / self.rate if self.rate > 0 else float("nan")


@dataclass(frozen=True)
class StudyOutcome:
    """What :func:`run_study` did.

    Attributes:
        total: Runs of the spec (distinct).
        skipped: Runs already in the table, not run again.
        done: Runs run now; ``failed`` of them with an error.
        elapsed: First submission to last result [s].
        run_seconds: Sum of the runs' ``wall_s`` [s].
        threads: Worker threads of the cluster.
        dashboard: The Dask dashboard's address ("" when run serially).
    """

    total: int
    skipped: int
    done: int
    failed: int
    elapsed: float
    run_seconds: float
    threads: int
    dashboard: str

    @property
    def runs_per_second(self) -> float:
        return self.done / self.elapsed if self.elapsed > 0 else float("nan")

    @property
    def overhead_per_run(self) -> float:
        """Worker-thread time per run spent outside :func:`run_one` [s]."""
        if not self.done:
            return float("nan")
        return (self.elapsed * self.threads - self.run_seconds) / self.done

    @property
    def overhead_fraction(self) -> float:
        """:attr:`overhead_per_run` over the mean run's wall time."""
        if not self.done or self.run_seconds <= 0:
            return float("nan")
        return self.overhead_per_run / (self.run_seconds / self.done)


def prepare_folder(spec: StudySpec, out: str | Path) -> Path:
    """Create the study folder ``out`` with ``spec.toml``; a folder of another study is refused.

    Raises:
        InvalidArgument: ``out/spec.toml`` holds a different spec.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path, text = out / "spec.toml", spec.toml_text()
    if path.exists() and path.read_text() != text:
        raise InvalidArgument(
            "out", f"{out} holds another study (its spec.toml differs); choose another folder"
        )
    path.write_text(text)
    return path


def pending_runs(
    spec: StudySpec,
    out: str | Path,
    retry_failed: bool = False,
    only: str | None = None,
    limit: int | None = None,
) -> tuple[list[RunSpec], int]:
    """The spec's distinct runs not yet in the table of ``out``, and how many were skipped.

    Args:
        retry_failed: Run again the runs whose row has an error.
        only: Just the run with this ``run_id`` (whether or not it is in the table).
        limit: At most this many runs (the first pending ones), e.g. for a short benchmark.

    Raises:
        InvalidArgument: ``only`` is not a run of the spec.
    """
    runs = list({run.run_id: run for run in spec.runs()}.values())
    if only is not None:
        chosen = [run for run in runs if run.run_id == only]
        if not chosen:
            raise InvalidArgument("only", f"{only!r} is not a run of study {spec.name!r}")
        return chosen, 0
    done = done_ids(out, include_failed=not retry_failed) if Path(out).exists() else set()
    todo = [run for run in runs if run.run_id not in done]
    skipped = len(runs) - len(todo)
    return (todo if limit is None else todo[:limit]), skipped


def warm_up() -> None:
    """Import the kernels and run one tiny simulation (numba's cache loaded) in this process."""
    from adaptkin.sim.presets import paper_experiment

    paper_experiment(duration=0.02, rate=500.0).run()


def connect(scheduler: str | None = None, workers: int | None = None) -> tuple[Any, Any]:
    """A Dask client: to ``scheduler`` (or ``DASK_SCHEDULER_ADDRESS``), else to a new
    LocalCluster of ``workers`` processes (default: the cores) of one thread, with
    :data:`WORKER_ENV`, its dashboard on a free port.

    Returns:
        ``(client, cluster)``; ``cluster`` is None for a given scheduler.

    Raises:
        MissingExtra: dask[distributed] is not installed.
    """
    distributed = require_distributed()
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        return distributed.Client(address), None
    import logging

    cluster = distributed.LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        env=WORKER_ENV,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
    )
    return distributed.Client(cluster), cluster


def run_study(
    spec: StudySpec,
    out: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: Callable[[StudyProgress], None] | None = None,
    on_start: Callable[[str, int], None] | None = None,
    flush_seconds: float = 5.0,
    client: Any = None,
    serial: bool = False,
    limit: int | None = None,
) -> StudyOutcome:
    """Run every missing run of ``spec`` and append the rows to the table of ``out``.

    Args:
        spec: The study.
        out: The study folder (``spec.toml``, ``table/``), created if needed.
        scheduler: Address of a running Dask scheduler; default ``DASK_SCHEDULER_ADDRESS``, else
            a LocalCluster is started (and closed at the end).
        workers: Worker processes of that LocalCluster; default: the cores.
        retry_failed: Run again the runs whose row has an error.
        progress: Called after each finished run.
        on_start: Called once the cluster is up, with the dashboard's address and the threads.
        flush_seconds: Longest time a finished row waits before it is written [s].
        client: A ``dask.distributed.Client`` to use instead (not closed here).
        serial: Run in this process, one run after the other, without Dask.
        limit: Run at most this many of the missing runs.

    Raises:
        InvalidArgument: ``out`` holds another study.
        MissingExtra: dask[distributed] or pyarrow is not installed.
    """
    prepare_folder(spec, out)
    todo, skipped = pending_runs(spec, out, retry_failed, limit=limit)
    if serial:
        return _serial(
            todo, skipped, TableWriter(out, flush_seconds=flush_seconds), progress, on_start
        )
    own_client, cluster = (client, None) if client is not None else connect(scheduler, workers)
    writer = TableWriter(out, flush_seconds=flush_seconds)
    try:
        threads = sum(own_client.nthreads().values())
        dashboard = str(getattr(own_client, "dashboard_link", "") or "")
        own_client.run(warm_up)
        if on_start is not None:
            on_start(dashboard, threads)
        return _distributed(own_client, todo, skipped, writer, progress, threads, dashboard)
    finally:
        writer.close()
        if client is None:
            own_client.close()
            if cluster is not None:
                cluster.close()


def _serial(
    todo: list[RunSpec],
    skipped: int,
    writer: TableWriter,
    progress: Callable[[StudyProgress], None] | None,
    on_start: Callable[[str, int], None] | None,
) -> StudyOutcome:
    warm_up()
    if on_start is not None:
        on_start("", 1)
    start, failed, seconds = time.perf_counter(), 0, 0.0
    try:
        for k, run in enumerate(todo):
            row = run_one(run)
            writer.add(row)
            failed += bool(row["error"])
            seconds += row["wall_s"]
            if progress is not None:
                progress(StudyProgress(len(todo), k + 1, failed, time.perf_counter() - start))
    finally:
        writer.close()
    elapsed = time.perf_counter() - start
    return StudyOutcome(len(todo) + skipped, skipped, len(todo), failed, elapsed, seconds, 1, "")


def _distributed(
    client: Any,
    todo: list[RunSpec],
    skipped: int,
    writer: TableWriter,
    progress: Callable[[StudyProgress], None] | None,
    threads: int,
    dashboard: str,
) -> StudyOutcome:
    distributed = require_distributed()
    in_flight = max(4 * threads, 64)
    runs = {f"run-{run.run_id}": run for run in todo}
    queue = iter(todo)
    start = time.perf_counter()
    futures = [
        client.submit(run_one, run, key=f"run-{run.run_id}", pure=False)
        for run in itertools.islice(queue, in_flight)
    ]
    pending = distributed.as_completed(futures)
    done = failed = 0
    seconds = 0.0
    for future in pending:
        try:
            row = future.result()
        except Exception as error:  # KilledWorker, a lost connection: the run's row says so
            row = empty_row(runs[future.key], f"{type(error).__name__}: {error}")
        future.release()
        writer.add(row)
        done += 1
        failed += bool(row["error"])
        seconds += 0.0 if math.isnan(row["wall_s"]) else row["wall_s"]
        following = next(queue, None)
        if following is not None:
            pending.add(
                client.submit(run_one, following, key=f"run-{following.run_id}", pure=False)
            )
        if progress is not None:
            progress(StudyProgress(len(todo), done, failed, time.perf_counter() - start))
    elapsed = time.perf_counter() - start
    return StudyOutcome(
        len(todo) + skipped, skipped, done, failed, elapsed, seconds, threads, dashboard
    )
