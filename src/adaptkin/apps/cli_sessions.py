"""``adaptkin identify --session A --session B ...``: one calibration of several sessions, each
in its own tracker frame (:func:`adaptkin.calibration.session_identification.identify_sessions`);
``cli_identify`` dispatches here."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from adaptkin.apps.cli_common import output_folder
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot


def identify_sessions_command(
    urdf: Path, frame: str, sessions: tuple[Path, ...], session_marker: bool, model: str,
    scales: tuple[float | None, ...] | None, log_path: Path | None, validate_path: Path | None,
    frames_path: Path | None, out: Path, bag: dict[str, Any], weight: float | None = None,
    compliance: bool = False,
) -> None:  # fmt: skip
    """``identify --session A --session B ...`` (:func:`adaptkin.calibration.
    session_identification.identify_sessions`)."""
    from adaptkin.calibration.geometric_fit import FitSettings
    from adaptkin.calibration.session_identification import identify_sessions
    from adaptkin.io.logs import read_log

    others = {"--log": log_path, "--validate": validate_path, "--frames": frames_path,
              "--bag": bag.get("bag")}  # fmt: skip
    given = [name for name, value in others.items() if value is not None]
    if given:
        raise InvalidArgument(
            "--session", f"cannot be combined with {', '.join(given)} (check each session with "
            "adaptkin check --frames frames_<session>.json)",
        )  # fmt: skip
    if len(sessions) < 2:
        raise InvalidArgument("--session", f"give two or more sessions, got {len(sessions)}")
    names = [path.stem.removesuffix(".log") for path in sessions]
    if len(set(names)) != len(names):
        raise InvalidArgument("--session", f"the files' names must differ, got {names}")
    output_folder(out)
    nominal = Robot.from_urdf(urdf)
    logs = [read_log(path, robot=nominal) for path in sessions]
    choice = {} if scales is None else {"prior_scales": scales}
    settings = None if weight is None else FitSettings(orientation_weight=weight)
    ident = identify_sessions(nominal, frame, logs, names, model, session_marker, settings,
                              compliance=compliance, **choice)  # type: ignore[arg-type]  # fmt: skip
    written = ident.write(out)
    for line in ident.lines():
        click.echo(line)
    for warning in ident.warnings:
        click.echo(f"warning: {warning}", err=True)
    click.echo(f"wrote {out}/" + ", ".join(written))
