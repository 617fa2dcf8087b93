"""Command line: ``adaptkin paper``, ``adaptkin simulate``.

Every command writes into ``--out DIR``: ``run.npz`` (schema in :mod:`adaptkin.run_result`) and
the paper's figures as PNG, and prints a summary table. Library errors are printed as one line
and exit with status 2.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .controller import ControllerSettings
from .exceptions import AdaptkinError, InvalidArgument
from .parameters import ParameterSet
from .presets import paper_experiment
from .robot import Robot
from .run_result import RunResult
from .simulation import Experiment
from .starts import choose_start
from .task import Task
from .trajectories import JointExcitation, PaperCircle, Trajectory

console = Console()


def library_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn adaptkin errors into a one-line message and exit status 2."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except AdaptkinError as error:
            raise click.ClickException(f"{type(error).__name__}: {error}") from error

    return wrapper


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


def run_and_write(experiment: Experiment, out: Path, plots: bool = True) -> RunResult:
    """Run with a progress bar, write run.npz, figures and summary.json, print the table."""
    from rich.progress import Progress

    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("simulating", total=1.0)
        result = experiment.run(progress=lambda f: progress.update(bar, completed=f))
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "run.npz")
    (out / "summary.json").write_text(json.dumps(summary_dict(result), indent=2))
    if plots:
        from .plots import plot_run

        plot_run(result, out)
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
]


def with_common(command: Callable[..., Any]) -> Callable[..., Any]:
    for option in reversed(common):
        command = option(command)
    return command


@main.command()
@with_common
@library_errors
def paper(duration: float, rate: float, noise: float, seed: int, out: Path, no_plots: bool) -> None:
    """Run the paper's 2-link experiment (Sec. V)."""
    experiment = paper_experiment(duration=duration, rate=rate, noise_std=noise, seed=seed)
    run_and_write(experiment, out, plots=not no_plots)


@main.command()
@click.option(
    "--urdf",
    type=click.Path(path_type=Path),
    required=True,
    help="nominal URDF (the initial estimate)",
)
@click.option(
    "--true-urdf",
    type=click.Path(path_type=Path),
    required=True,
    help="URDF of the simulated true arm",
)
@click.option("--frame", required=True, help="end-effector frame")
@click.option("--axes", required=True, help="task axes, e.g. x,y")
@click.option("--joints", required=True, help="active joints, as many as axes")
@click.option("--params", required=True, help="parameter names or glob patterns, comma-separated")
@click.option(
    "--trajectory",
    type=click.Choice(["excitation", "paper"]),
    default="excitation",
    show_default=True,
    help="desired trajectory",
)
@click.option("--q0", help="initial active-joint positions [rad], comma-separated")
@click.option("--bounds", help="LO:HI [m] for every parameter (default: nominal +- 0.2 m)")
@with_common
@library_errors
def simulate(
    urdf: Path,
    true_urdf: Path,
    frame: str,
    axes: str,
    joints: str,
    params: str,
    trajectory: str,
    q0: str | None,
    bounds: str | None,
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    no_plots: bool,
) -> None:
    """Simulate identification of any URDF arm against a true URDF."""
    nominal = Robot.from_urdf(urdf)
    true_robot = Robot.from_urdf(true_urdf)
    task = Task.create(nominal, frame, axes, joints)
    parameters = ParameterSet(nominal, params.split(","))
    start = parse_floats(q0, "--q0")
    if start is None:
        start = choose_start(nominal, parameters, task, seed=seed)
    task = Task.create(nominal, frame, axes, joints, q_locked=task.configuration(start))
    settings = ControllerSettings()
    if bounds is not None:
        lo_hi = parse_floats(bounds.replace(":", ","), "--bounds")
        if lo_hi is None or lo_hi.size != 2:
            raise InvalidArgument("--bounds", f"expected LO:HI, got {bounds!r}")
        p = len(parameters)
        settings = ControllerSettings(bounds=(np.full(p, lo_hi[0]), np.full(p, lo_hi[1])))
    desired: Trajectory
    if trajectory == "paper":
        if task.dim != 2:
            raise InvalidArgument("--trajectory", "the paper's circle needs two task axes")
        desired = PaperCircle()
    else:
        from .regressor import KinematicRegressor

        desired = JointExcitation(KinematicRegressor(nominal, parameters, task), start, seed=seed)
    experiment = Experiment(
        nominal,
        true_robot,
        parameters,
        task,
        desired,
        settings,
        q0=start,
        duration=duration,
        rate=rate,
        noise_std=noise,
        seed=seed,
    )
    run_and_write(experiment, out, plots=not no_plots)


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
@click.option("--stack-size", type=int, default=100, show_default=True)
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
    strict: bool,
    out: Path,
) -> None:
    """Identify joint-origin translations from a measurement log (no controller)."""
    from .identify import IdentifySettings, identify_from_log, validate, write_identification
    from .logs import read_log

    nominal = Robot.from_urdf(urdf)
    task = Task.create(nominal, frame, axes, joints, square=False)
    patterns = params.split(",") if params else chain_parameters(nominal, frame)
    parameters = ParameterSet(nominal, patterns)
    log = read_log(log_path, robot=nominal)
    settings = IdentifySettings(window=window, record_interval=1.25 * window, stack_size=stack_size)
    ident = identify_from_log(nominal, parameters, task, log, settings, strict=strict)
    validation = None
    if validate_path is not None:
        held_out = read_log(validate_path, robot=nominal)
        validation = validate(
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


def chain_parameters(robot: Robot, frame: str) -> list[str]:
    """Names of every joint-origin translation that moves ``frame``."""
    from .parameters import all_parameters

    model = robot.model
    fid = robot.frame_id(frame)
    support = set(int(j) for j in model.supports[int(model.frames[fid].parentJoint)])
    return [
        p.name
        for p in all_parameters(robot)
        if any(
            (t.kind == "frame" and t.index == fid) or (t.kind == "joint" and t.index in support)
            for t in p.targets
        )
    ]


__all__ = ["main"]
