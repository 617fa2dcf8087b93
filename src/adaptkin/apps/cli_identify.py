"""``adaptkin identify``: joint-origin translations from a measurement log (no controller).

With ``--bag`` instead of ``--log``, the log is made from a ROS bag first
(:func:`adaptkin.apps.cli_bag.bag_input`).

Writes the report, results and calibrated URDFs of
:func:`adaptkin.calibration.report.write_identification` into ``--out``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from adaptkin.apps.cli_bag import bag_input, bag_options
from adaptkin.apps.cli_common import library_errors, output_folder, torques_urdf_option
from adaptkin.apps.cli_sessions import identify_sessions_command
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

if TYPE_CHECKING:
    from adaptkin.calibration.log_identification import Identification


@click.command()
@click.option("--urdf", type=click.Path(path_type=Path), required=True, help="nominal URDF")
@click.option("--log", "log_path", type=click.Path(path_type=Path), help="CSV log (or --bag)")
@click.option("--frame", required=True, help="measured frame (e.g. tool0)")
@click.option("--axes", default="x,y,z", show_default=True, help="measured axes")
@click.option(
    "--joints",
    help="logged joints used (any number; default: the log's joint columns that the URDF has, "
    "with --bag the bag's)",
)
@click.option(
    "--params",
    default=None,
    help="parameter names or glob patterns (default: every joint origin on the frame's chain)",
)
@click.option(
    "--validate", "validate_path", type=click.Path(path_type=Path), help="held-out CSV log"
)
@click.option(
    "--window",
    type=click.FloatRange(min=0.0, min_open=True),
    default=0.2,
    show_default=True,
    help="window dt_w [s] (> 0; lengthened to 2 sample periods of a slower log)",
)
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
@click.option(
    "--model",
    type=click.Choice(["translations", "offsets", "full"]),
    default="translations",
    show_default=True,
    help="translations: the streaming and batch translation fit; offsets / full: the batch "
    "full-model fit (Levenberg-Marquardt, priors by cross-validation, model comparison)",
)
@click.option("--base", is_flag=True, help="fit the root's pose in the tracker frame too")
@click.option("--marker", is_flag=True, help="fit the marker's position in --frame too")
@click.option(
    "--compliance",
    is_flag=True,
    help="with --model offsets|full: also each revolute joint's gravity compliance [rad/Nm] "
    "(an offset proportional to its gravity torque, from the URDF's inertias; in report.json, "
    "not in calibrated.urdf)",
)
@click.option(
    "--world-link",
    help="with --model offsets|full: add this link (the tracker frame) as the calibrated URDF's "
    "root, fixed at the calibrated base pose",
)
@click.option(
    "--prior-log",
    "prior_log_path",
    type=click.Path(path_type=Path),
    help="with --model offsets|full: another session's CSV log on which to choose the prior "
    "scale (default: cross-validation over --log)",
)
@click.option(
    "--prior-scale",
    help="with --model offsets|full: fix the prior scale (a number, in units of the default "
    "sigmas, or 'none') instead of choosing it",
)
@click.option(
    "--orientation-weight",
    help="with --model offsets|full and a 6-D pose log: the noise ratio sigma_position / "
    "sigma_orientation [m/rad] that weighs orientation rows (default 0.1: 1 mrad as 0.1 mm), or "
    "'auto': estimated from the log's residuals",
)
@click.option(
    "--frames",
    "frames_path",
    type=click.Path(path_type=Path),
    help="a previous calibration's frames.json: the base pose and the marker start there (with "
    "--urdf its calibrated.urdf and --base --params 'base.*': re-register a moved tracker)",
)
@torques_urdf_option
@click.option(
    "--session",
    "session_paths",
    type=click.Path(path_type=Path),
    multiple=True,
    help="a session's CSV log, repeated: one geometry on every session, each with its own "
    "tracker frame (instead of --log; writes frames_<session>.json per session)",
)
@click.option(
    "--session-marker",
    is_flag=True,
    help="with --session: a marker of its own per session (a marker body mounted again)",
)
@click.option("--out", type=click.Path(path_type=Path), required=True, help="output folder")
@bag_options
@library_errors
def identify(
    urdf: Path,
    log_path: Path | None,
    frame: str,
    axes: str,
    joints: str | None,
    params: str | None,
    validate_path: Path | None,
    window: float,
    stack_size: int,
    information: str,
    strict: bool,
    model: str,
    base: bool,
    marker: bool,
    compliance: bool,
    world_link: str | None,
    prior_log_path: Path | None,
    prior_scale: str | None,
    orientation_weight: str | None,
    frames_path: Path | None,
    torques_urdf: Path | None,
    session_paths: tuple[Path, ...],
    session_marker: bool,
    out: Path,
    **bag: Any,
) -> None:
    """Identify the geometry from a measurement log or a ROS bag (no controller)."""
    from adaptkin.calibration.log_identification import IdentifySettings, identify_from_log
    from adaptkin.calibration.log_validation import validate_on_log
    from adaptkin.calibration.report import write_identification
    from adaptkin.io.logs import read_log

    scales = prior_scales(prior_scale)
    if (prior_log_path is not None or scales is not None) and model == "translations":
        raise InvalidArgument("--prior-log/--prior-scale", "need --model offsets or full")
    weight = weight_option(orientation_weight)
    if weight == "auto" and session_paths:
        raise InvalidArgument("--orientation-weight", "'auto' goes with one --log: estimate the "
                              "ratio on one session, then state it for --session")  # fmt: skip
    if (
        weight is not None
        and not session_paths
        and model == "translations"
        and not (base or marker)
    ):
        raise InvalidArgument("--orientation-weight", "goes with --model offsets|full, --base or "
                              "--marker (the full model's batch fit) or --session")  # fmt: skip
    if compliance and model == "translations":
        raise InvalidArgument("--compliance", "goes with --model offsets|full")
    if frames_path is not None and model == "translations" and not (base or marker):
        raise InvalidArgument(
            "--frames", "needs the full model's fit: --model offsets|full, --base or --marker"
        )
    if session_paths or session_marker:
        identify_sessions_command(urdf, frame, session_paths, session_marker, model, scales,
                                  log_path, validate_path, frames_path, out, bag,
                                  weight if isinstance(weight, float) else None,
                                  compliance)  # fmt: skip
        return
    output_folder(out)
    nominal = Robot.from_urdf(urdf)
    log_path, joints = bag_input(nominal, frame, log_path, joints, out, bag)
    if model != "translations" or base or marker:
        identify_full_model(
            nominal, frame, log_path, model, base, marker, params, validate_path, out, world_link,
            prior_log_path, scales, frames_path, weight, compliance,
            None if torques_urdf is None else Robot.from_urdf(torques_urdf),
        )  # fmt: skip
        return
    log = read_log(log_path, robot=nominal)
    task = Task.create(nominal, frame, axes, joints, square=False)
    patterns = params.split(",") if params else chain_parameter_names(nominal, frame)
    parameters = ParameterSet(nominal, patterns)
    settings = IdentifySettings(window=window, stack_size=stack_size, information=information)
    ident = identify_from_log(nominal, parameters, task, log, settings)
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
    if strict:
        refuse_undetermined(ident, out)
    click.echo((out / "report.md").read_text())
    write_identify_report(ident, nominal, task, log, validation,
                          None if validate_path is None else held_out, out)  # fmt: skip
    for warning in ident.warnings:
        click.echo(f"warning: {warning}", err=True)
    from adaptkin.apps.predicted_lines import identification_prediction

    measured = None if validation is None else validation["calibrated"]["rms"]
    held = None if validate_path is None else held_out
    line = identification_prediction(nominal, parameters, task, ident, log, held, measured, out)
    click.echo(line)
    click.echo(
        f"wrote {out}/calibrated.urdf, calibrated_streaming.urdf, results.json, "
        f"estimates.npz, report.md, report.html (streaming vs batch: max z = "
        f"{summary['agreement_max_z']:.2f})"
    )


def write_identify_report(ident, nominal, task, log, validation, held_out, out):  # type: ignore[no-untyped-def]
    """``report.html`` (:mod:`adaptkin.views.report_html`) and, with a held-out log, a warning
    per joint it moves outside the training log's range."""
    from adaptkin.calibration.report_data import identification_report
    from adaptkin.views.report_html import write_report

    report = identification_report(ident, nominal, task, log, validation, held_out,
                                   title=f"adaptkin identify: {log.path}")  # fmt: skip
    write_report(report, out / "report.html")
    for line in report.range_warnings:
        click.echo(f"WARNING: the held-out log moves outside the learned joint range: {line}")


def write_geometric_report(ident, nominal, log, held_out, out):  # type: ignore[no-untyped-def]
    """``report.html`` of ``identify --model`` (:mod:`adaptkin.calibration.geometric_report`)
    and, with a held-out log, a warning per joint it moves outside the training log's range."""
    from adaptkin.calibration.geometric_report import geometric_identification_report
    from adaptkin.views.report_html import write_report

    title = f"adaptkin identify --model: {log.path}"
    report = geometric_identification_report(ident, nominal, log, held_out, title=title)
    write_report(report, out / "report.html")
    for line in report.range_warnings:
        click.echo(f"WARNING: the held-out log moves outside the learned joint range: {line}")


def refuse_undetermined(ident: Identification, out: Path, shown: int = 5) -> None:
    """``--strict``: fail when some parameter is not determined on its own. The message names
    the count and the first ``shown``; the report (written, the calibrated URDFs removed)
    lists every one with its hint."""
    from adaptkin.calibration.log_identification import DETERMINED
    from adaptkin.exceptions import NotIdentifiable

    support = ident.absolute_fit.support
    names = [n for n, s in zip(ident.parameters.names, support, strict=True) if s < DETERMINED]
    if not names:
        return
    for name in ("calibrated.urdf", "calibrated_streaming.urdf"):
        (out / name).unlink(missing_ok=True)
    more = f", ... ({len(names) - shown} more)" if len(names) > shown else ""
    raise NotIdentifiable(
        f"--strict: {len(names)} of {len(support)} parameters are not determined on their own "
        f"by the log ({', '.join(names[:shown])}{more}); each with what would determine it in "
        f"{out / 'report.md'} (no calibrated URDF written)"
    )


def identify_full_model(
    nominal: Robot,
    frame: str,
    log_path: Path,
    model: str,
    base: bool,
    marker: bool,
    params: str | None,
    validate_path: Path | None,
    out: Path,
    world_link: str | None = None,
    prior_log_path: Path | None = None,
    scales: tuple[float | None, ...] | None = None,
    frames_path: Path | None = None,
    orientation_weight: float | str | None = None,
    compliance: bool = False,
    torques: Robot | None = None,
) -> None:
    """``identify --model offsets|full`` (:func:`adaptkin.calibration.geometric_identification.
    identify_geometry`) and its ``report.html``; with ``--validate``, the held-out RMS of the
    calibrated model; with ``--frames``, the base and the marker start from that file."""
    import json

    from adaptkin.calibration.frames_file import read_frames
    from adaptkin.calibration.geometric_fit import predict
    from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
    from adaptkin.calibration.geometric_validation import orientation_errors
    from adaptkin.io.logs import read_log

    log = read_log(log_path, robot=nominal)
    prior_log = None if prior_log_path is None else read_log(prior_log_path, robot=nominal)
    choice = {} if scales is None else {"prior_scales": scales}
    frames = None if frames_path is None else read_frames(frames_path)
    ident = identify_geometry(
        nominal, frame, log, model, base, marker, None if params is None else params.split(","),
        prior_log=prior_log, frames=frames, orientation_weight=orientation_weight,
        compliance=compliance, torques=torques, **choice,  # type: ignore[arg-type]
    )  # fmt: skip
    written = ident.write(out, world_link)
    for line in ident.lines():
        click.echo(line)
    for warning in ident.warnings:
        click.echo(f"warning: {warning}", err=True)
    held_out = None if validate_path is None else read_log(validate_path, robot=nominal)
    write_geometric_report(ident, nominal, log, held_out, out)
    written.append("report.html")
    if validate_path is not None:
        assert held_out is not None
        q, x, R = log_arrays(nominal, held_out)
        x_model, R_model, _ = predict(ident.geometry, ident.fit.theta, q)
        rms = float(np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1))))
        angle = ""
        report = json.loads((out / "report.json").read_text())
        if R is not None:
            errors = orientation_errors(R, R_model)
            report["held_out_orientation_rms_rad"] = float(np.sqrt(np.mean(errors**2)))
            angle = f", orientation {report['held_out_orientation_rms_rad'] * 1e3:.4f} mrad"
        click.echo(f"held-out RMS on {validate_path.name}: {rms * 1e3:.4f} mm{angle} ({len(q)} "
                   "samples)")  # fmt: skip
        report["held_out_rms_m"] = rms
        (out / "report.json").write_text(json.dumps(report, indent=2))
    click.echo(f"wrote {out}/" + ", ".join(written))


def weight_option(text: str | None) -> float | str | None:
    """``--orientation-weight``: None (the default), ``"auto"`` or a ratio > 0 [m/rad]."""
    return positive_or_word(text, "auto", "--orientation-weight", " [m/rad]")


def prior_scales(text: str | None) -> tuple[float | None, ...] | None:
    """``--prior-scale``: None (choose), or the one scale (``none``: no prior)."""
    value = positive_or_word(text, "none", "--prior-scale")
    return None if value is None else ((None,) if value == "none" else (float(value),))


def positive_or_word(
    text: str | None, word: str, option: str, unit: str = ""
) -> float | str | None:
    """An option's value: None when not given, ``word`` (any case), or a finite number > 0.

    Raises:
        InvalidArgument: Anything else, naming ``option`` and what is valid.
    """
    if text is None or text.strip().lower() == word:
        return None if text is None else word
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise InvalidArgument(option, f"must be a number > 0{unit} or '{word}', got {text!r}")
    return value
