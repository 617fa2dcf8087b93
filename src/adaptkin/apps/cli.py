"""Command line: ``adaptkin paper``, ``simulate``, ``robots``, ``identifiability``,
``identify`` (and ``bench``).

``paper`` and ``simulate`` write into ``--out DIR``: ``run.npz`` (schema in
:mod:`adaptkin.sim.run_result`), the paper's figures as PNG and a summary; ``identify`` writes its
report, results and calibrated URDFs there. Library errors are printed as one line and exit with
status 2.
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.control.controller import ControllerSettings
from adaptkin.exceptions import AdaptkinError, InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.run_result import RunResult
from adaptkin.sim.trajectories import PaperCircle

console = Console()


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


def summary_dict(result: RunResult) -> dict[str, Any]:
    """Machine-readable summary written as ``summary.json``."""
    return {
        "param_names": result.param_names,
        "phi_true": result.phi_true.tolist(),
        "phi_initial": result.phi_initial.tolist(),
        "phi_final": result.phi_final.tolist(),
        "max_abs_phi_error_final": float(np.abs(result.phi_error[-1]).max()),
        "tracking_error_final": float(result.error_norm[-1]),
        "duration": float(result.t[-1]),
    }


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
    from rich.progress import Progress

    live = None
    output_folder(out)
    if html is not None:  # fail before simulating, not after
        from adaptkin.views import require_meshcat

        require_meshcat()
    if view:
        from adaptkin.views import LiveView

        live = LiveView(experiment)
        console.print(f"Meshcat viewer: {live.url()}")
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("simulating", total=1.0)
        result = experiment.run(progress=lambda f: progress.update(bar, completed=f), callback=live)
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "run.npz")
    (out / "summary.json").write_text(json.dumps(summary_dict(result), indent=2))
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
    return result


@click.group()
@click.version_option(package_name="adaptkin")
def main() -> None:
    """adaptkin: online identification of robot-arm geometry from URDF."""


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
    for option in reversed(common):
        command = option(command)
    return command


@main.command()
@with_common
@library_errors
def paper(
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    no_plots: bool,
    svg: bool,
    view: bool,
    html: Path | None,
) -> None:
    """Run the paper's 2-link experiment (Sec. V)."""
    experiment = paper_experiment(duration=duration, rate=rate, noise_std=noise, seed=seed)
    run_and_write(experiment, out, plots=not no_plots, view=view, html=html, svg=svg)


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


def print_identifiability(report: Any) -> None:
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


@main.command()
@library_errors
def robots() -> None:
    """List the catalogue's arms with their joints and end-effector frames."""
    from adaptkin.arms.catalogue import available_robots

    table = Table(title="Robots (example-robot-data)")
    for column in ("name", "joints", "end-effector frames", "description"):
        table.add_column(column)
    for entry in available_robots():
        table.add_row(
            entry.name,
            ", ".join(entry.joints),
            ", ".join(entry.end_effector_frames),
            escape(entry.description),
        )
    console.print(table)


@main.command()
@robot_options
@click.option("--samples", type=int, default=200, show_default=True, help="random configurations")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="print the report as JSON")
@library_errors
def identifiability(
    robot_name: str | None,
    urdf: Path | None,
    package_dirs: tuple[Path, ...],
    frame: str | None,
    axes: str,
    joints: str | None,
    params: str | None,
    samples: int,
    seed: int,
    as_json: bool,
) -> None:
    """Which selected parameters the task's position measurements can identify.

    Default: every origin translation on the chain to the frame, every chain joint moving.
    """
    from adaptkin.arms.setup import chain_joints, default_frame, load_robot
    from adaptkin.calibration.identifiability import analyse

    robot = load_robot(robot_name, urdf, package_dirs)
    frame = default_frame(robot) if frame is None else frame
    names = chain_parameter_names(robot, frame) if params is None else params.split(",")
    joint_names = chain_joints(robot, frame) if joints is None else joints
    task = Task.create(robot, frame, axes, joint_names, square=False)
    report = analyse(robot, ParameterSet(robot, names), task, samples=samples, seed=seed)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2))
    else:
        print_identifiability(report)


@main.command()
@robot_options
@click.option(
    "--true-urdf",
    type=click.Path(path_type=Path),
    help="URDF of the simulated true arm (default: --perturb the nominal one)",
)
@click.option(
    "--perturb",
    type=float,
    default=0.005,
    show_default=True,
    help="std [m] of the perturbation of every selected parameter (true arm, seeded)",
)
@click.option(
    "--information",
    type=click.Choice(["stack", "sum"]),
    default="sum",
    show_default=True,
    help="sum: every sample's window and absolute point summed into the learning term (reaches "
    "batch least squares with noise, docs/performance.md); stack: the paper's history stack "
    "(30 points, singular-value maximisation)",
)
@click.option(
    "--trajectory",
    type=click.Choice(["excitation", "paper"]),
    default="excitation",
    show_default=True,
    help="desired trajectory",
)
@click.option("--q0", help="initial active-joint positions [rad], comma-separated")
@click.option("--bounds", help="LO:HI [m] for every parameter (default: initial +- 0.2 m)")
@click.option(
    "--paper-stack",
    is_flag=True,
    help="window integrals only in the stack (the paper); default adds absolute positions",
)
@with_common
@library_errors
def simulate(
    robot_name: str | None,
    urdf: Path | None,
    package_dirs: tuple[Path, ...],
    frame: str | None,
    axes: str,
    joints: str | None,
    params: str | None,
    true_urdf: Path | None,
    perturb: float,
    trajectory: str,
    q0: str | None,
    bounds: str | None,
    paper_stack: bool,
    information: str,
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    no_plots: bool,
    svg: bool,
    view: bool,
    html: Path | None,
) -> None:
    """Simulate identification of any URDF arm (catalogue name or file).

    Only the identifiable combinations are estimated; the others stay at nominal. Writes run.npz,
    summary.json, identifiability.json, validation.json, calibrated.urdf (and true.urdf when the
    truth is drawn with --perturb) into --out.
    """
    from adaptkin.arms.setup import (
        ARM_SETTINGS,
        ARM_STACK_SETTINGS,
        arm_experiment,
        load_robot,
        validate_setup,
    )

    nominal = load_robot(robot_name, urdf, package_dirs)
    true_robot = None if true_urdf is None else Robot.from_urdf(true_urdf, package_dirs)
    from dataclasses import replace

    settings = ARM_SETTINGS if information == "sum" else ARM_STACK_SETTINGS
    if paper_stack:
        settings = replace(settings, absolute_points=False)
    setup = arm_experiment(
        nominal,
        frame=frame,
        axes=axes,
        joints=joints,
        params=None if params is None else params.split(","),
        true_robot=true_robot,
        perturb=perturb,
        seed=seed,
        duration=duration,
        rate=rate,
        noise_std=noise,
        settings=settings,
        q0=parse_floats(q0, "--q0"),
        trajectory=PaperCircle() if trajectory == "paper" else None,
    )
    if trajectory == "paper" and setup.task.dim != 2:
        raise InvalidArgument("--trajectory", "the paper's circle needs two task axes")
    if bounds is not None:
        lo_hi = parse_floats(bounds.replace(":", ","), "--bounds")
        if lo_hi is None or lo_hi.size != 2:
            raise InvalidArgument("--bounds", f"expected LO:HI, got {bounds!r}")
        p = len(setup.parameters)
        setup.experiment.settings = replace_settings(
            settings, (np.full(p, lo_hi[0]), np.full(p, lo_hi[1]))
        )
    print_identifiability(setup.report)
    result = run_and_write(setup.experiment, out, plots=not no_plots, view=view, html=html, svg=svg)
    (out / "identifiability.json").write_text(json.dumps(setup.report.to_dict(), indent=2))
    setup.write_calibrated_urdf(result.phi_final, out / "calibrated.urdf")
    written = ["calibrated.urdf"]
    if true_urdf is None:
        setup.write_true_urdf(out / "true.urdf")
        written.append("true.urdf")
    report = validate_setup(setup, result.phi_final, seed=seed)
    (out / "validation.json").write_text(json.dumps(report.to_dict(), indent=2))
    console.print(
        f"sigma_min(Jhat) along the run: min {np.nanmin(result.sigma_min):.3g}, "
        f"final {result.sigma_min[-1]:.3g}"
    )
    for line in report.lines():
        console.print(line)
    console.print(
        f"wrote {out}/" + ", ".join(written + ["identifiability.json", "validation.json"])
    )


def replace_settings(settings: ControllerSettings, bounds: tuple[Any, Any]) -> ControllerSettings:
    """``settings`` with other projection bounds."""
    from dataclasses import replace

    return replace(settings, bounds=bounds)


@main.command()
@click.option("--urdf", type=click.Path(path_type=Path), required=True, help="nominal URDF")
@click.option("--log", "log_path", type=click.Path(path_type=Path), required=True, help="CSV log")
@click.option("--frame", required=True, help="measured frame (e.g. tool0)")
@click.option("--axes", default="x,y,z", show_default=True, help="measured axes")
@click.option("--joints", required=True, help="logged joints used (any number)")
@click.option(
    "--params",
    default=None,
    help="parameter names or glob patterns (default: every joint origin on the frame's chain)",
)
@click.option(
    "--validate", "validate_path", type=click.Path(path_type=Path), help="held-out CSV log"
)
@click.option("--window", type=float, default=0.2, show_default=True, help="window dt_w [s]")
@click.option(
    "--information",
    type=click.Choice(["sum", "stack"]),
    default="sum",
    show_default=True,
    help="streaming estimator: every window summed, or the paper's history stack",
)
@click.option(
    "--stack-size", type=int, default=100, show_default=True, help="with --information stack"
)
@click.option("--strict", is_flag=True, help="fail unless every parameter is determined alone")
@click.option("--out", type=click.Path(path_type=Path), required=True, help="output folder")
@library_errors
def identify(
    urdf: Path,
    log_path: Path,
    frame: str,
    axes: str,
    joints: str,
    params: str | None,
    validate_path: Path | None,
    window: float,
    stack_size: int,
    information: str,
    strict: bool,
    out: Path,
) -> None:
    """Identify joint-origin translations from a measurement log (no controller)."""
    from adaptkin.calibration.log_identification import (
        IdentifySettings,
        identify_from_log,
        validate_on_log,
    )
    from adaptkin.calibration.report import write_identification
    from adaptkin.io.logs import read_log

    output_folder(out)
    nominal = Robot.from_urdf(urdf)
    task = Task.create(nominal, frame, axes, joints, square=False)
    patterns = params.split(",") if params else chain_parameter_names(nominal, frame)
    parameters = ParameterSet(nominal, patterns)
    log = read_log(log_path, robot=nominal)
    settings = IdentifySettings(
        window=window,
        record_interval=1.25 * window,
        stack_size=stack_size,
        information=information,
    )
    ident = identify_from_log(nominal, parameters, task, log, settings, strict=strict)
    validation = None
    if validate_path is not None:
        held_out = read_log(validate_path, robot=nominal)
        validation = validate_on_log(
            nominal,
            parameters,
            task,
            {
                "nominal": parameters.nominal,
                "calibrated": ident.calibrated,
                "streaming": ident.streaming_completed,
            },
            held_out,
        )
    summary = write_identification(ident, nominal, task, out, urdf, validation)
    click.echo((out / "report.md").read_text())
    click.echo(
        f"wrote {out}/calibrated.urdf, calibrated_streaming.urdf, results.json, "
        f"estimates.npz, report.md (streaming vs batch: max z = {summary['agreement_max_z']:.2f})"
    )


@main.command()
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="write the figures here")
@click.option("--quick", is_flag=True, help="short runs (seconds, for smoke tests)")
@click.option(
    "--cases",
    help="comma-separated subset of: paper_2link, ur5_pose6, panda_pos3, ur5_pose6_stack, "
    "panda_pos3_stack",
)
@click.option("--no-memory", is_flag=True, help="skip the peak-memory subprocess")
@click.option(
    "--markdown",
    "markdown_path",
    type=click.Path(path_type=Path),
    help="also write the table as Markdown",
)
@library_errors
def bench(
    json_path: Path | None,
    quick: bool,
    cases: str | None,
    no_memory: bool,
    markdown_path: Path | None,
) -> None:
    """Time the control step, its parts and the Pinocchio floor; simulation speed; memory."""
    from adaptkin.apps.bench import bench_markdown, bench_table, run_bench

    names = None if cases is None else [c.strip() for c in cases.split(",") if c.strip()]
    rows = run_bench(names, quick=quick, memory=not no_memory)
    console.print(bench_table(rows))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(rows, indent=2))
        console.print(f"wrote {json_path}")
    if markdown_path is not None:
        markdown_path.parent.mkdir(parents=True, exist_ok=True)
        markdown_path.write_text(bench_markdown(rows))
        console.print(f"wrote {markdown_path}")


@main.command()
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="write every run here")
@click.option("--quick", is_flag=True, help="one seed, two noise levels, 2 s runs (smoke test)")
@click.option("--seeds", type=int, default=3, show_default=True, help="seeds per noise level")
@click.option("--duration", type=float, default=10.0, show_default=True, help="run length [s]")
@click.option(
    "--estimators",
    default="stack,sum",
    show_default=True,
    help="comma-separated online estimators: stack, stack200, sum",
)
@click.option("--peer", is_flag=True, help="also FIGAROH on static UR5 postures (bench extra)")
@click.option(
    "--markdown",
    "markdown_path",
    type=click.Path(path_type=Path),
    help="write the summary as the markdown table of docs/performance.md",
)
@library_errors
def accuracy(
    json_path: Path | None,
    quick: bool,
    seeds: int,
    duration: float,
    estimators: str,
    peer: bool,
    markdown_path: Path | None,
) -> None:
    """Online estimate vs batch least squares on the same data (UR5 6-D, Panda 3-D)."""
    from adaptkin.apps.accuracy import accuracy_markdown, accuracy_study, accuracy_table, summarise

    names = tuple(e.strip() for e in estimators.split(",") if e.strip())
    if quick:
        rows = accuracy_study(
            noise_levels=(0.0, 1e-4), seeds=(0,), duration=2.0, rate=500.0, estimators=names
        )
    else:
        rows = accuracy_study(seeds=tuple(range(seeds)), duration=duration, estimators=names)
    summary = summarise(rows)
    console.print(accuracy_table(summary), width=max(console.width, 160))
    output: dict[str, Any] = {"runs": rows, "summary": summary}
    if peer:
        from adaptkin.apps.peer import peer_study

        output["peer"] = peer_study(seeds=(0,) if quick else tuple(range(seeds)))
        for row in output["peer"]:
            console.print(
                f"UR5, {row['postures']} static postures, noise {row['noise_mm']:.2f} mm, seed "
                f"{row['seed']}: held-out RMS FIGAROH {row['heldout_rms_figaroh_mm']:.4f} mm in "
                f"{row['figaroh_s']:.2f} s, adaptkin batch "
                f"{row['heldout_rms_adaptkin_batch_mm']:.4f} mm in {row['adaptkin_batch_s']:.3f} s"
            )
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(output, indent=2))
        console.print(f"wrote {json_path}")
    if markdown_path is not None:
        markdown_path.parent.mkdir(parents=True, exist_ok=True)
        markdown_path.write_text(accuracy_markdown(summary))
        console.print(f"wrote {markdown_path}")


__all__ = ["main"]


if __name__ == "__main__":
    main()
