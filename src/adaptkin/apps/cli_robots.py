"""``adaptkin robots`` and ``adaptkin identifiability``: the catalogue, and what a task can
identify."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.markup import escape
from rich.table import Table

from adaptkin.apps.cli_common import console, library_errors, print_identifiability, robot_options
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


@click.command()
@click.option("--json", "as_json", is_flag=True, help="print the catalogue as JSON")
@library_errors
def robots(as_json: bool) -> None:
    """List the catalogue's arms with their joints and end-effector frames (the default first).

    Load one in Python with ``Robot.from_catalogue(NAME)``.
    """
    from adaptkin.model.catalogue import available_robots

    if as_json:
        entries = [
            {
                "name": entry.name,
                "joints": list(entry.joints),
                "end_effector_frames": list(entry.end_effector_frames),
                "default_frame": entry.default_frame,
                "urdf": str(entry.urdf_path),
                "package_dirs": [str(d) for d in entry.package_dirs],
                "description": entry.description,
            }
            for entry in available_robots()
        ]
        click.echo(json.dumps(entries, indent=2))
        return
    table = Table(title="Robots (example-robot-data)")
    for column in ("name", "joints", "end-effector frames", "description"):
        table.add_column(column, overflow="fold")
    for entry in available_robots():
        table.add_row(
            entry.name,
            ", ".join(entry.joints),
            ", ".join(entry.end_effector_frames),
            escape(entry.description),
        )
    console.print(table)


@click.command()
@robot_options
@click.option("--samples", type=int, default=200, show_default=True, help="random configurations")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="print the report as JSON")
@click.option(
    "--model",
    type=click.Choice(["translations", "offsets", "full"]),
    help="full geometric model preset (joint zeros, origin rotations); default: translations "
    "of the translation-only model",
)
@click.option("--base", is_flag=True, help="also the tracker frame (base pose), with --model")
@click.option("--marker", is_flag=True, help="also the marker position, with --model")
@library_errors
def identifiability(
    robot_name: str | None,
    urdf: Path | None,
    package_dirs: tuple[Path, ...],
    frame: str | None,
    axes: str | None,
    joints: str | None,
    params: str | None,
    samples: int,
    seed: int,
    as_json: bool,
    model: str | None,
    base: bool,
    marker: bool,
) -> None:
    """Which selected parameters the task's position measurements can identify.

    Default: every origin translation on the chain to the frame, every chain joint moving.
    With --model (and --base, --marker): the full geometric model at the nominal, with what
    each dependent parameter moves with and which data would make it identifiable.
    """
    from adaptkin.arms.setup import chain_joints, default_frame, load_robot
    from adaptkin.calibration.identifiability import analyse

    robot = load_robot(robot_name, urdf, package_dirs)
    frame = default_frame(robot) if frame is None else frame
    names = chain_parameter_names(robot, frame) if params is None else params.split(",")
    joint_names = chain_joints(robot, frame) if joints is None else joints
    task = Task.create(robot, frame, "x,y,z" if axes is None else axes, joint_names, square=False)
    if model is not None or base or marker:
        _geometric(robot, frame, task, model or "translations", base, marker, params,
                   samples, seed, as_json)  # fmt: skip
        return
    report = analyse(robot, ParameterSet(robot, names), task, samples=samples, seed=seed)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2))
    else:
        print_identifiability(report)


def _geometric(
    robot: Robot, frame: str, task: Task, model: str, base: bool, marker: bool,
    params: str | None, samples: int, seed: int, as_json: bool,
) -> None:  # fmt: skip
    """``identifiability --model``: the full geometric model's report."""
    from adaptkin.calibration.geometric_identifiability import analyse_geometry
    from adaptkin.calibration.identifiability import random_configurations
    from adaptkin.model.geometric_model import GeometricModel
    from adaptkin.model.geometry_parameters import preset_names

    names = params.split(",") if params else preset_names(robot, frame, model, base, marker)
    geometry = GeometricModel(robot, frame, names)
    orientation = 0.1 if task.has_orientation else None
    q = random_configurations(robot, task, samples, seed)
    report = analyse_geometry(geometry, q, orientation=orientation, seed=seed)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2))
        return
    console.print(
        f"full geometric model on {frame!r}, {'6-D pose' if orientation else 'positions'}, "
        f"joints {','.join(task.joints)} ({samples} configurations, nominal model): "
        f"{len(report.base_parameters)} of {len(names)} parameters identifiable, condition "
        f"number {report.condition:.3g}"
    )
    console.print("base parameters: " + ", ".join(report.base_parameters))
    table = Table(title="Dependent parameters (kept at nominal)")
    for column in ("parameter", "moves with (first order)", "would be identifiable if"):
        table.add_column(column)
    for name, (combo, hint) in report.dependent.items():
        table.add_row(name, escape(combo), escape(hint))
    console.print(table)
