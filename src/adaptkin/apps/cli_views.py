"""What the simulating commands share around a run: the live view, the recorded HTML scene,
the still image and the figures (``--view``, ``--html``, ``--still``, ``--error-scale``,
``--svg``), and the summary table. The viewer extra is imported only when a view is asked for.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.markup import escape
from rich.table import Table

from adaptkin.apps.cli_common import console, output_folder, with_progress
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.run_result import RunResult

__all__ = [
    "check_views", "finish_live", "finish_views", "run_and_write", "start_views",
    "summary_table", "write_scenes",
]  # fmt: skip


def summary_table(result: RunResult) -> Table:
    """True, initial and final estimate, and error, per parameter; final tracking error."""
    table = Table(title="Identification summary")
    for column in ("parameter", "true [m]", "initial [m]", "final [m]", "error [m]"):
        table.add_column(
            escape(column), justify="left" if column == "parameter" else "right", overflow="fold"
        )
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
        f"{result.final_error_text()} at t = {result.t[-1]:.2f} s; "
        f"max |phi error| = {np.abs(result.phi_error[-1]).max():.2e} m"
    )
    return table


def start_views(
    experiment: Any,
    out: Path,
    view: bool,
    html: Path | None,
    still: float | None = None,
    error_scale: float = 1.0,
) -> Any:
    """Before simulating: create ``--out``, check the viewer extra for ``--html`` and the
    browser for ``--still`` (fail before the run, not after), open the live view for
    ``--view``; returns it (or None). ``experiment``: an
    :class:`~adaptkin.sim.experiment.Experiment` or a
    :class:`~adaptkin.sim.geometric_experiment.GeometricExperiment`."""
    check_views(experiment.duration, out, view, html, still, error_scale)
    if not view:
        return None
    from adaptkin.views import LiveView

    live = LiveView(experiment, error_scale=error_scale)
    console.print(f"Meshcat viewer: {live.url()}")
    console.print(
        "  " + "; ".join(label for _, label in live.scene.legend())
        + ": grey, orange, green, blue"
    )  # fmt: skip
    return live


def check_views(
    duration: float,
    out: Path,
    view: bool,
    html: Path | None,
    still: float | None,
    error_scale: float,
) -> None:
    """The view options' checks of :func:`start_views` (``duration`` [s] of the run)."""
    output_folder(out)
    if not (np.isfinite(error_scale) and error_scale > 0):
        raise InvalidArgument("--error-scale", f"must be a factor > 0, got {error_scale}")
    if view or html is not None or still is not None:
        from adaptkin.views import require_meshcat

        require_meshcat()
    if still is not None:
        from adaptkin.exceptions import MissingExtra
        from adaptkin.views import find_browser

        if not np.isfinite(still) or not 0 <= still <= duration:
            raise InvalidArgument("--still", f"must be a time in [0, {duration}] s, got {still}")
        if find_browser() is None:
            raise MissingExtra("--still", "viewer", "chromium-headless-shell (a system package)")


def finish_views(
    result: RunResult,
    experiment: Experiment,
    out: Path,
    live: Any,
    plots: bool = True,
    html: Path | None = None,
    svg: bool = False,
    still: float | None = None,
    error_scale: float = 1.0,
) -> None:
    """After ``run.npz`` and ``summary.json`` are written: figures (PNG, and SVG with ``svg``),
    the HTML scene, the still image ``scene.png`` at ``still`` [s], the live view's recording,
    the summary table."""
    if plots:
        from adaptkin.views.plots import plot_run

        plot_run(result, out, formats=("png", "svg") if svg else ("png",))
    arms = (experiment.nominal, experiment.true_robot, experiment.parameters)

    def scene() -> Any:
        from adaptkin.views import ComparisonScene

        return ComparisonScene(*arms, result.frame, error_scale=error_scale)

    write_scenes(result, scene, out, html, still)
    finish_live(live, result)
    console.print(summary_table(result))
    console.print(f"wrote {out}/run.npz, summary.json" + (" and figures" if plots else ""))


def write_scenes(
    result: RunResult,
    scene: Callable[[], Any],
    out: Path,
    html: Path | None,
    still: float | None,
) -> None:
    """``--html`` (the recorded scene) and ``--still`` (``scene.png`` at ``still`` [s]) of a run
    drawn in ``scene()`` (a new :class:`~adaptkin.views.ComparisonScene` per page)."""
    from adaptkin.views.html_recording import scene_html, write_text

    if html is not None:
        write_text(scene_html(scene(), result), html)
        console.print(f"wrote {html}")
    if still is not None:
        import tempfile

        from adaptkin.views import screenshot

        with tempfile.TemporaryDirectory() as folder:
            page = write_text(scene_html(scene(), result, play=False, still_time=still),
                              Path(folder) / "scene.html")  # fmt: skip
            screenshot(page, out / "scene.png", wait_ms=5000)
        console.print(f"wrote {out}/scene.png (t = {result.t[result.at(still)]:.3f} s)")


def finish_live(live: Any, result: RunResult) -> None:
    """The live view's recording of the finished run; on a terminal, wait for Enter."""
    if live is None:
        return
    live.finish(result)
    if sys.stdin.isatty():  # the address was printed when the viewer started
        click.prompt(
            "Run recorded in the viewer (Animations menu); press Enter to quit",
            default="",
            show_default=False,
        )


def run_and_write(
    experiment: Experiment,
    out: Path,
    plots: bool = True,
    view: bool = False,
    html: Path | None = None,
    svg: bool = False,
    still: float | None = None,
    error_scale: float = 1.0,
) -> RunResult:
    """Run with a progress bar, write run.npz, figures and summary.json, print the table.

    ``view`` shows the run live in Meshcat, ``html`` writes the recorded scene, ``still`` the
    scene at that time [s] as ``scene.png``, ``svg`` adds SVG figures (the scenes need the
    ``viewer`` extra); ``error_scale`` exaggerates the ghost's error in the scenes.
    """
    live = start_views(experiment, out, view, html, still, error_scale)
    result = with_progress(lambda progress: experiment.run(progress=progress, callback=live))
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "run.npz")
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2))
    finish_views(result, experiment, out, live, plots, html, svg, still, error_scale)
    return result
