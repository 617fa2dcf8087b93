"""``adaptkin identify``: joint-origin translations from a measurement log (no controller).

Writes the report, results and calibrated URDFs of
:func:`adaptkin.calibration.report.write_identification` into ``--out``.
"""

from __future__ import annotations

from pathlib import Path

import click

from adaptkin.apps.cli_common import library_errors, output_folder
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


@click.command()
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
