"""What the commands share: error handling, option groups, parsing, running with progress.

Library errors (:class:`adaptkin.exceptions.AdaptkinError`) and file errors (``OSError``) are
printed as one line and exit with status 2 (:func:`library_errors`).
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from adaptkin.calibration.identifiability import IdentifiabilityReport
from adaptkin.exceptions import AdaptkinError, InvalidArgument
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.run_result import RunResult

console = Console()

T = TypeVar("T")


class LibraryError(click.ClickException):
    """An adaptkin error reported on the command line: one line, exit status 2."""

    exit_code = 2


def library_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn adaptkin errors into a one-line message and exit status 2."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except AdaptkinError as error:
            raise LibraryError(f"{type(error).__name__}: {error}") from error
        except OSError as error:  # a file the command writes or reads (--html, figures, ...)
            raise LibraryError(f"{type(error).__name__}: {error}") from error

    return wrapper


def output_folder(out: Path) -> Path:
    """Create ``--out`` before any work, so that a bad folder fails at once."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InvalidArgument("--out", f"cannot create the folder {out}: {error}") from None
    return out


def parse_floats(text: str | None, argument: str) -> np.ndarray | None:
    """``"0.1,-0.2"`` -> array, or None."""
    if text is None:
        return None
    try:
        return np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise InvalidArgument(argument, f"expected comma-separated numbers, got {text!r}") from None


common = [
    click.option("--duration", type=float, default=20.0, show_default=True, help="[s]"),
    click.option("--rate", type=float, default=1000.0, show_default=True, help="control [Hz]"),
    click.option(
        "--noise", type=float, default=0.0, show_default=True, help="position noise std [m]"
    ),
    click.option("--seed", type=int, default=0, show_default=True),
    click.option("--out", type=click.Path(path_type=Path), required=True, help="output folder"),
    click.option("--no-plots", is_flag=True, help="skip the PNG figures"),
    click.option("--svg", is_flag=True, help="also write the figures as SVG"),
    click.option("--view", is_flag=True, help="show the run live in Meshcat (viewer extra)"),
    click.option(
        "--html",
        type=click.Path(path_type=Path),
        help="write the run as a self-contained Meshcat HTML animation (viewer extra)",
    ),
]


def with_common(command: Callable[..., Any]) -> Callable[..., Any]:
    """The options of a simulation: duration, rate, noise, seed, output, figures, views."""
    for option in reversed(common):
        command = option(command)
    return command


def robot_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """``--robot NAME`` | ``--urdf PATH`` (+ ``--package-dir``), ``--frame``, ``--axes``,
    ``--joints``, ``--params``."""
    options = [
        click.option("--robot", "robot_name", help="catalogue robot (see `adaptkin robots`)"),
        click.option(
            "--urdf", type=click.Path(path_type=Path), help="nominal URDF (instead of --robot)"
        ),
        click.option(
            "--package-dir",
            "package_dirs",
            multiple=True,
            type=click.Path(path_type=Path),
            help="folder resolving package:// URIs (repeatable)",
        ),
        click.option("--frame", help="end-effector frame (default: the robot's first)"),
        click.option(
            "--axes", default="x,y,z", show_default=True, help="task axes, e.g. x,y,z,rx,ry,rz"
        ),
        click.option(
            "--joints", help="active joints, as many as axes (default: the chain, if as many)"
        ),
        click.option(
            "--params",
            help="parameter names or glob patterns (default: every origin on the chain)",
        ),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def print_identifiability(report: IdentifiabilityReport) -> None:
    """Rank, base parameters and what is kept at nominal."""
    console.print(
        f"identifiability of {len(report.parameter_names)} parameters for frame "
        f"{report.frame!r}, joints {','.join(report.joints)} ({report.samples} configurations): "
        f"rank {report.rank} from absolute positions, {report.rank_differences} from position "
        "differences (window integrals)"
    )
    table = Table(title="Identifiable combinations (estimated)")
    table.add_column("base parameter = its value + deviations of others absorbed")
    for line in report.combination_texts():
        table.add_row(escape(line))
    console.print(table)
    if report.unidentifiable:
        console.print(
            "not identifiable, kept at nominal (absorbed above): "
            + ", ".join(report.unidentifiable)
        )
    if report.invisible:
        console.print("never move the frame: " + ", ".join(report.invisible))
    for name, links in report.shared.items():
        console.print(
            f"estimated {name} is shared with other branches: a change moves {', '.join(links)}"
        )


def summary_table(result: RunResult) -> Table:
    """True, initial and final estimate, and error, per parameter; final tracking error."""
    table = Table(title="Identification summary")
    for column in ("parameter", "true [m]", "initial [m]", "final [m]", "error [m]"):
        table.add_column(escape(column), justify="left" if column == "parameter" else "right")
    final = result.phi_final
    for k, name in enumerate(result.param_names):
        table.add_row(
            name,
            f"{result.phi_true[k]:.6f}",
            f"{result.phi_initial[k]:.6f}",
            f"{final[k]:.6f}",
            f"{final[k] - result.phi_true[k]:+.2e}",
        )
    table.caption = (
        f"final |e| = {result.error_norm[-1]:.2e} m at t = {result.t[-1]:.2f} s; "
        f"max |phi error| = {np.abs(result.phi_error[-1]).max():.2e} m"
    )
    return table


def start_views(experiment: Experiment, out: Path, view: bool, html: Path | None) -> Any:
    """Before simulating: create ``--out``, check the viewer extra for ``--html`` (fail before
    the run, not after), open the live view for ``--view``; returns it (or None)."""
    output_folder(out)
    if html is not None:
        from adaptkin.views import require_meshcat

        require_meshcat()
    if not view:
        return None
    from adaptkin.views import LiveView

    live = LiveView(experiment)
    console.print(f"Meshcat viewer: {live.url()}")
    return live


def with_progress(run: Callable[[Callable[[float], None]], T]) -> T:
    """``run(progress)`` under a transient progress bar; ``progress`` takes the fraction done."""
    from rich.progress import Progress

    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("simulating", total=1.0)
        return run(lambda f: progress.update(bar, completed=f))


def finish_views(
    result: RunResult,
    experiment: Experiment,
    out: Path,
    live: Any,
    plots: bool = True,
    html: Path | None = None,
    svg: bool = False,
) -> None:
    """After ``run.npz`` and ``summary.json`` are written: figures (PNG, and SVG with ``svg``),
    the HTML scene, the live view's recording, the summary table."""
    if plots:
        from adaptkin.views.plots import plot_run

        plot_run(result, out, formats=("png", "svg") if svg else ("png",))
    if html is not None:
        from adaptkin.views import write_html

        write_html(result, experiment.nominal, experiment.true_robot, experiment.parameters, html)
        console.print(f"wrote {html}")
    if live is not None:
        live.finish(result)
        if sys.stdin.isatty():
            click.prompt(
                f"Run recorded in the viewer ({live.url()}, Animations menu); press Enter to quit",
                default="",
                show_default=False,
            )
    console.print(summary_table(result))
    console.print(f"wrote {out}/run.npz, summary.json" + (" and figures" if plots else ""))


def run_and_write(
    experiment: Experiment,
    out: Path,
    plots: bool = True,
    view: bool = False,
    html: Path | None = None,
    svg: bool = False,
) -> RunResult:
    """Run with a progress bar, write run.npz, figures and summary.json, print the table.

    ``view`` shows the run live in Meshcat, ``html`` writes the recorded scene, ``svg`` adds SVG
    figures (both need the ``viewer`` extra for the scene).
    """
    live = start_views(experiment, out, view, html)
    result = with_progress(lambda progress: experiment.run(progress=progress, callback=live))
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "run.npz")
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2))
    finish_views(result, experiment, out, live, plots=plots, html=html, svg=svg)
    return result
