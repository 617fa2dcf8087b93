"""``adaptkin study``: Monte Carlo studies on Dask, their Parquet table and summary.

``adaptkin study SPEC --out DIR`` runs the study (:func:`adaptkin.studies.runner.run_study`) on a
LocalCluster of ``--workers`` processes (default: the cores), on the scheduler at ``--scheduler``
(or ``DASK_SCHEDULER_ADDRESS``), or ``--serial`` in this process; it prints progress and, at the
end, runs per second and the scheduler overhead per run. ``adaptkin study SPEC --only RUN_ID``
runs one run alone and prints its row. ``adaptkin study --summary DIR`` prints the summary
(:func:`adaptkin.studies.summary.study_summary`) and writes ``summary.txt`` and ``summary.png``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from adaptkin.apps.cli_common import console, library_errors
from adaptkin.exceptions import InvalidArgument


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes}m{rest:02d}s" if minutes else f"{rest}s"


def _summary(out: Path, plot: bool, worst: int) -> None:
    from adaptkin.studies.summary import study_summary

    summary = study_summary(out, plot=plot, worst=worst)
    console.print(summary.text(), markup=False, highlight=False, soft_wrap=True)
    console.print(f"wrote {out / 'summary.txt'}" + (f", {out / 'summary.png'}" if plot else ""))


def _only(spec_path: Path, run_id: str, out: Path | None) -> None:
    from adaptkin.studies.run_one import run_one
    from adaptkin.studies.runner import pending_runs
    from adaptkin.studies.spec import load_spec
    from adaptkin.studies.table import write_part

    spec = load_spec(spec_path)
    (run,), _ = pending_runs(spec, out or Path("-"), only=run_id)
    row = run_one(run)
    for key, value in row.items():
        console.print(f"{key:>28} = {value!r}", markup=False, highlight=False)
    if out is not None:
        write_part(out, [row])
        console.print(f"appended to {out / 'table'}")


@click.command()
@click.argument("spec", required=False, type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="study folder (spec.toml, table/)")
@click.option("--scheduler", help="address of a running Dask scheduler (tcp://HOST:PORT)")
@click.option("--workers", type=int, help="worker processes of the local cluster [cores]")
@click.option("--serial", is_flag=True, help="run in this process, without Dask")
@click.option("--retry-failed", is_flag=True, help="run again the runs that have an error")
@click.option("--only", "only", metavar="RUN_ID", help="run this one run alone, print its row")
@click.option("--limit", type=int, help="run at most this many of the missing runs")
@click.option(
    "--flush-seconds",
    type=float,
    default=5.0,
    show_default=True,
    help="longest wait of a finished run's row before it is written to the table [s]",
)
@click.option("--list", "list_runs", is_flag=True, help="print the runs' count and factors only")
@click.option("--summary", "summary_dir", type=click.Path(path_type=Path), help="summarise DIR")
@click.option("--no-plot", is_flag=True, help="with --summary: no summary.png")
@click.option("--worst", type=int, default=5, show_default=True, help="worst runs listed")
@library_errors
def study(
    spec: Path | None,
    out: Path | None,
    scheduler: str | None,
    workers: int | None,
    serial: bool,
    retry_failed: bool,
    only: str | None,
    limit: int | None,
    flush_seconds: float,
    list_runs: bool,
    summary_dir: Path | None,
    no_plot: bool,
    worst: int,
) -> None:
    """Run the study SPEC (TOML) into --out DIR, on Dask; or summarise one (--summary DIR)."""
    if summary_dir is not None:
        _summary(summary_dir, not no_plot, worst)
        return
    if spec is None:
        raise InvalidArgument("SPEC", "give a study spec (TOML), or --summary DIR")
    if only is not None:
        _only(spec, only, out)
        return
    from adaptkin.studies.spec import load_spec

    study_spec = load_spec(spec)
    if list_runs:
        runs = study_spec.runs()
        console.print(
            f"study {study_spec.name!r}: {len(runs)} runs "
            f"({len({r.run_id for r in runs})} distinct); varies: "
            f"{', '.join(study_spec.varied) or 'nothing'}"
        )
        return
    if out is None:
        raise InvalidArgument("--out", "give the study folder (--out DIR)")
    if not flush_seconds > 0:
        raise InvalidArgument("--flush-seconds", f"must be > 0, got {flush_seconds}")
    if workers is not None and workers < 1:
        raise InvalidArgument("--workers", f"must be >= 1, got {workers}")
    from adaptkin.studies.runner import StudyProgress, run_study

    last = [0.0]

    def started(dashboard: str, threads: int) -> None:
        where = f"dashboard {dashboard}" if dashboard else "serial, in this process"
        console.print(f"{threads} worker thread(s); {where}")

    def progress(state: StudyProgress) -> None:
        now = time.monotonic()
        if now - last[0] < 1.0 and state.done < state.total:
            return
        last[0] = now
        console.print(
            f"done {state.done}/{state.total}, failed {state.failed}, "
            f"{state.rate:.2f} runs/s, ETA {_duration(state.eta)}",
            highlight=False,
        )

    outcome = run_study(
        study_spec,
        out,
        scheduler=scheduler,
        workers=workers,
        retry_failed=retry_failed,
        progress=progress,
        on_start=started,
        serial=serial,
        limit=limit,
        flush_seconds=flush_seconds,
    )
    if outcome.skipped:
        console.print(f"skipped {outcome.skipped} runs already in the table")
    if outcome.done:
        console.print(
            f"{outcome.done} runs ({outcome.failed} failed) in {outcome.elapsed:.1f} s on "
            f"{outcome.threads} thread(s): {outcome.runs_per_second:.3f} runs/s; mean run "
            f"{outcome.run_seconds / outcome.done:.3f} s; "
            f"{'scheduler' if outcome.dashboard or not serial else 'runner'} overhead "
            f"{outcome.overhead_per_run * 1e3:.1f} ms per run "
            f"({outcome.overhead_fraction:.1%} of a run)",
            highlight=False,
            soft_wrap=True,
        )
    console.print(f"table: {out / 'table'}; summary: adaptkin study --summary {out}")
