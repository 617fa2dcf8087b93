"""What the commands share: error handling, option groups, parsing, running with progress.

Library errors (:class:`adaptkin.exceptions.AdaptkinError`) and file errors (``OSError``) are
printed as one line and exit with status 2 (:func:`library_errors`).
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import click
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from adaptkin.calibration.identifiability import IdentifiabilityReport
from adaptkin.exceptions import AdaptkinError, InvalidArgument


def _console(stderr: bool = False) -> Console:
    """A rich console; not on a terminal (a pipe, a file), 200 columns wide unless ``COLUMNS``
    says otherwise, so that tables keep every name whole."""
    console = Console(stderr=stderr)
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console = Console(stderr=stderr, width=200)
    return console


console = _console()
#: Progress lines go to stderr, so that stdout stays the command's output.
progress_console = _console(stderr=True)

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
    click.option(
        "--still",
        "still",
        type=float,
        help="also write scene.png, the scene at time T [s] (viewer extra + headless Chromium)",
    ),
    click.option(
        "--error-scale",
        type=float,
        default=1.0,
        show_default=True,
        help="draw the ghost's error (estimate - truth) this many times larger in --view, --html "
        "and --still (said in the scene's legend)",
    ),
]


#: ``--torques-urdf``: for ``identify``, ``plan`` and ``check`` with a ``frames.json`` holding
#: gravity compliances, the URDF whose gravity torques they refer to.
torques_urdf_option = click.option(
    "--torques-urdf",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="with a frames.json holding gravity compliances: the URDF they were calibrated from, "
    "whose gravity torques they refer to (default: --urdf's)",
)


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
            "--axes",
            help="task axes, e.g. x,y,z,rx,ry,rz (default: identifiability x,y,z; simulate the "
            "pose on 6-joint chains, else x,y,z or the axes a shorter chain moves)",
        ),
        click.option(
            "--joints",
            help="active joints (default: the chain; simulate: as many as axes, the best "
            "conditioned of the chain)",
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
    table.add_column("base parameter = its value + deviations of others absorbed", overflow="fold")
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


def kernels_compiled() -> bool:
    """Whether numba's on-disk cache seems to hold the control step (else the first run compiles
    the kernels, ~30-60 s once). A guess from the cache's index files."""
    import adaptkin._kernels as kernels

    folders = [Path(kernels.__file__).parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        folders.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    return any(next(f.rglob("step.controller_step-*.nbi"), None) for f in folders if f.is_dir())


def say_compiling() -> None:
    """One line before a first run that will compile the kernels."""
    if not kernels_compiled():
        progress_console.print(
            "first run here: compiling the numba kernels (~30-60 s, cached on disk after)"
        )


@contextmanager
def stages(title: str) -> Iterator[Callable[[str], None]]:
    """Progress of a long command by stage: ``with stages("bench") as stage: stage("1/6 x")``.

    On a terminal, a spinner line shows the current stage; otherwise one line per stage on
    stderr, with the time since the start [s].
    """
    start = time.perf_counter()
    say_compiling()
    if progress_console.is_terminal:
        with progress_console.status(title) as status:
            yield lambda text: status.update(f"{title}: {escape(text)}")
    else:

        def line(text: str) -> None:
            elapsed = time.perf_counter() - start
            progress_console.print(f"[{elapsed:6.1f} s] {title}: {escape(text)}")

        yield line
    progress_console.print(f"{title}: done in {time.perf_counter() - start:.1f} s")


def with_progress(run: Callable[[Callable[[float], None]], T]) -> T:
    """``run(progress)`` under a transient progress bar; ``progress`` takes the fraction done.
    Not on a terminal: a line at 0, 25, 50, 75 and 100 % on stderr instead."""
    say_compiling()
    if not progress_console.is_terminal:
        start, marks = time.perf_counter(), [0.0, 0.25, 0.5, 0.75, 1.0]

        def line(fraction: float) -> None:
            while marks and fraction >= marks[0]:
                elapsed = time.perf_counter() - start
                progress_console.print(f"[{elapsed:6.1f} s] simulating: {marks.pop(0):.0%}")

        return run(line)
    from rich.progress import Progress

    with Progress(console=progress_console, transient=True) as progress:
        bar = progress.add_task("simulating", total=1.0)
        return run(lambda f: progress.update(bar, completed=f))


def given_on_command_line(name: str) -> bool:
    """Whether the current command's parameter ``name`` was given (not its default)."""
    context = click.get_current_context(silent=True)
    if context is None:
        return False
    return context.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE
