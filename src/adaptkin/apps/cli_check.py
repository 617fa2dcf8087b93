"""``adaptkin check``: a calibration (calibrated URDF + ``frames.json``, or ``--frame`` for a
log in the URDF root's frame) scored on a new log, nothing fitted
(:func:`adaptkin.calibration.calibration_check.check_calibration`)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from adaptkin.apps.cli_common import library_errors, torques_urdf_option


@click.command()
@click.option("--urdf", type=click.Path(path_type=Path), required=True,
              help="the calibrated URDF (identify's calibrated.urdf)")  # fmt: skip
@click.option("--frames", "frames_path", type=click.Path(path_type=Path),
              help="its frames.json (base pose, marker and the marker's frame)")  # fmt: skip
@click.option("--frame", help="instead of --frames: the measured frame, its origin measured in "
              "the URDF root's frame (a translation-model calibration)")  # fmt: skip
@click.option("--log", "log_path", type=click.Path(path_type=Path), required=True,
              help="CSV log to check on (x, y, z [m], optionally rx, ry, rz)")  # fmt: skip
@click.option("--reference", "reference_path", type=click.Path(path_type=Path),
              help="the calibration's log: warn where --log leaves its joint range")  # fmt: skip
@click.option("--json", "json_path", type=click.Path(path_type=Path),
              help="also write the figures to this JSON file")  # fmt: skip
@torques_urdf_option
@library_errors
def check(
    urdf: Path, frames_path: Path | None, frame: str | None, log_path: Path,
    reference_path: Path | None, json_path: Path | None, torques_urdf: Path | None,
) -> None:  # fmt: skip
    """Check a calibration on a new log: position (and orientation) errors, nothing fitted."""
    import numpy as np

    from adaptkin.calibration.calibration_check import check_calibration
    from adaptkin.calibration.frames_file import Frames, read_frames
    from adaptkin.exceptions import InvalidArgument
    from adaptkin.io.logs import read_log
    from adaptkin.model.robot import Robot

    if (frames_path is None) == (frame is None):
        raise InvalidArgument("--frames", "give the calibration's frames.json, or --frame F "
                              "for a log in the URDF root's frame (not both)")  # fmt: skip
    robot = Robot.from_urdf(urdf)
    if frames_path is not None:
        frames = read_frames(frames_path)
    else:
        robot.frame_id(str(frame))  # an unknown frame is named here, with the valid ones
        frames = Frames(np.zeros(3), np.zeros(3), str(frame), np.zeros(3))
    log = read_log(log_path, robot=robot)
    reference = None if reference_path is None else read_log(reference_path, robot=robot)
    torques = None if torques_urdf is None else Robot.from_urdf(torques_urdf)
    result = check_calibration(robot, frames, log, reference, torques=torques)
    for line in result.lines():
        click.echo(line)
    if json_path is not None:
        json_path.write_text(json.dumps(result.summary(), indent=2))
        click.echo(f"wrote {json_path}")
