"""``adaptkin paper`` and ``adaptkin simulate``: simulated identification runs.

Both write into ``--out``: ``run.npz`` (schema in :mod:`adaptkin.sim.run_result`), the paper's
figures as PNG and ``summary.json``; ``simulate`` also writes what
:class:`adaptkin.arms.pipeline.ArmSimulation` holds (identifiability, calibrated and true URDFs,
validation). ``simulate --model offsets|full`` runs :mod:`adaptkin.apps.simulate_full`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click
import numpy as np

from adaptkin.apps.cli_common import (
    console,
    given_on_command_line,
    library_errors,
    output_folder,
    parse_floats,
    print_identifiability,
    robot_options,
    with_common,
    with_progress,
)
from adaptkin.apps.cli_views import finish_views, run_and_write, start_views
from adaptkin.apps.simulate_full import (
    check_full_model_options,
    parse_true_compliance,
    simulate_full_model,
)
from adaptkin.calibration.joint_ranges import limit_warnings
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.trajectories import PaperCircle

if TYPE_CHECKING:
    from adaptkin.arms.setup import ArmSetup


@click.command()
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
    still: float | None,
    error_scale: float,
) -> None:
    """Run the paper's 2-link experiment (its Section V)."""
    experiment = paper_experiment(duration=duration, rate=rate, noise_std=noise, seed=seed)
    run_and_write(experiment, out, not no_plots, view, html, svg, still, error_scale)


def parse_bounds(text: str | None) -> tuple[float, float] | None:
    """``"LO:HI"`` [m] -> ``(lo, hi)``, or None."""
    if text is None:
        return None
    lo_hi = parse_floats(text.replace(":", ","), "--bounds")
    if lo_hi is None or lo_hi.size != 2:
        raise InvalidArgument("--bounds", f"expected LO:HI, got {text!r}")
    lo, hi = float(lo_hi[0]), float(lo_hi[1])
    if not lo < hi:
        raise InvalidArgument("--bounds", f"LO must be below HI, got {text!r}")
    return lo, hi


@click.command()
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
    type=click.Choice(["sum", "stack"]),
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
@click.option(
    "--excitation",
    type=click.Choice(["default", "designed", "active"]),
    default="default",
    show_default=True,
    help="joint excitation: the reachable multi-sine; a Fourier series optimised for the "
    "predicted held-out error (limits: the default's per-joint peak speed and acceleration); or "
    "that series adapted during the run towards what the estimator's information lacks "
    "(docs/method.md)",
)
@click.option(
    "--online-parameters",
    type=click.Choice(["identifiable", "all"]),
    default="identifiable",
    show_default=True,
    help="with --model offsets|full: what the controller estimates: only the columns the task "
    "identifies (the others held at nominal, as the batch fit holds them), or every selected "
    "parameter (docs/full-geometry.md)",
)
@click.option(
    "--registration-postures",
    type=click.IntRange(min=0),
    default=12,
    show_default=True,
    help="with --model offsets|full --base: the static postures of the tracker registration "
    "the run starts from and plans its path through (0: start at the nominal base)",
)
@click.option("--q0", help="initial active-joint positions [rad], comma-separated")
@click.option("--bounds", help="LO:HI [m] for every parameter (default: initial +- 0.2 m)")
@click.option(
    "--paper-stack",
    is_flag=True,
    help="window integrals only in the stack (the paper); default adds absolute positions",
)
@click.option(
    "--model",
    type=click.Choice(["translations", "offsets", "full"]),
    default="translations",
    show_default=True,
    help="parameter preset: origin translations; + joint zero offsets; + origin rotations "
    "(offsets and full run the re-linearised online estimator)",
)
@click.option("--base", is_flag=True, help="also identify the root's pose in the tracker frame")
@click.option("--marker", is_flag=True, help="also identify the marker in the task frame")
@click.option(
    "--perturb-angle",
    type=float,
    default=0.005,
    show_default=True,
    help="std [rad] of the true arm's origin rotations (joint offsets: twice it)",
)
@click.option(
    "--compliance",
    is_flag=True,
    help="with --model offsets|full: also estimate each revolute joint's gravity compliance "
    "online [rad/Nm] (an offset proportional to its gravity torque; with --true-compliance)",
)
@click.option(
    "--true-compliance",
    help="with --model offsets|full: the true arm's gravity compliances [rad/Nm], C for every "
    "revolute chain joint that carries mass or JOINT=C,... (negative: the joint yields to its "
    "load, the convention of <joint>.compliance); estimated online with --compliance, else "
    "'adaptkin identify --log OUT/run.npz --compliance' fits them (docs/full-geometry.md)",
)
@click.option(
    "--window",
    type=click.FloatRange(min=0.0, min_open=True),
    help="window dt_w [s] of the integrals (12)-(13) (default 0.01); lengthened to 2 control "
    "periods at low --rate",
)
@click.option(
    "--record-rate",
    type=click.FloatRange(min=0.0, min_open=True),
    help="rate [Hz] of the samples written to run.npz (default: every control step up to "
    "100 001 samples, fewer for longer runs); the controller runs at --rate",
)
@with_common
@library_errors
def simulate(
    robot_name: str | None,
    urdf: Path | None,
    package_dirs: tuple[Path, ...],
    frame: str | None,
    axes: str | None,
    joints: str | None,
    params: str | None,
    true_urdf: Path | None,
    perturb: float,
    trajectory: str,
    excitation: str,
    online_parameters: str,
    registration_postures: int,
    q0: str | None,
    bounds: str | None,
    paper_stack: bool,
    information: str,
    model: str,
    base: bool,
    marker: bool,
    perturb_angle: float,
    compliance: bool,
    true_compliance: str | None,
    window: float | None,
    record_rate: float | None,
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    no_plots: bool,
    svg: bool,
    view: bool,
    html: Path | None,
    still: float | None,
    error_scale: float,
) -> None:
    """Simulate identification of any URDF arm (catalogue name or file).

    Default task: the 6-D pose on a 6-joint chain, the 3-D position on the 3 best-conditioned
    joints of other chains, the axes a 1- or 2-joint chain moves best (said in the output).

    Only the identifiable combinations are estimated; the others stay at nominal. Writes run.npz,
    summary.json, identifiability.json, validation.json, calibrated.urdf (and true.urdf when the
    truth is drawn with --perturb) into --out.
    """
    from adaptkin.arms.default_task import default_task
    from adaptkin.arms.pipeline import prepare_simulation, run_simulation
    from adaptkin.arms.setup import default_frame, load_robot

    full_model = model != "translations" or base or marker
    if full_model:  # options first: nothing prints before they are checked
        check_full_model_options({
            "--true-urdf": true_urdf, "--information": information, "--trajectory": trajectory,
            "--q0": q0, "--bounds": bounds, "--paper-stack": paper_stack, "--window": window,
            "--record-rate": record_rate,
        })  # fmt: skip
    elif given_on_command_line("online_parameters"):
        raise InvalidArgument("--online-parameters", "chooses what the full model's controller "
                              "estimates: add --model full (or offsets)")  # fmt: skip
    if given_on_command_line("registration_postures") and not base:
        raise InvalidArgument("--registration-postures", "registers the tracker frame the base "
                              "pose is estimated in: add --base (with --model full)")  # fmt: skip
    if not full_model and given_on_command_line("perturb_angle"):  # no rotations to perturb
        raise InvalidArgument(
            "--perturb-angle", "perturbs origin rotations and joint offsets: add --model full "
            "(or offsets) to estimate them; the translation model's true arm moves by --perturb"
        )  # fmt: skip
    if not full_model and compliance:
        raise InvalidArgument(
            "--compliance", "gravity compliances are estimated with the full model: add --model "
            "full (or offsets)"
        )  # fmt: skip
    if not full_model and true_compliance is not None:
        raise InvalidArgument(
            "--true-compliance",
            "the true arm's gravity compliances are "
            "simulated with the full model: add --model full (or offsets)",
        )
    lo_hi = parse_bounds(bounds)
    start = parse_floats(q0, "--q0")
    output_folder(out)
    nominal = load_robot(robot_name, urdf, package_dirs)
    frame = default_frame(nominal) if frame is None else frame
    chosen = default_task(nominal, frame, axes, joints)
    if chosen.note:
        console.print(chosen.note)
    axes, joints = ",".join(chosen.axes), ",".join(chosen.joints)
    if full_model:
        simulate_full_model(
            nominal, frame, axes, joints, params, model, base, marker, perturb, perturb_angle,
            duration, rate, noise, seed, out, excitation, not no_plots, svg, view, html, still,
            error_scale, online_parameters, registration_postures,
            parse_true_compliance(true_compliance, nominal, frame), compliance,
        )  # fmt: skip
        return
    true_robot = None if true_urdf is None else Robot.from_urdf(true_urdf, package_dirs)
    setup = prepare_simulation(
        nominal,
        frame=frame,
        axes=axes,
        joints=joints,
        params=None if params is None else params.split(","),
        true_robot=true_robot,
        perturb=perturb,
        information=information,
        paper_stack=paper_stack,
        trajectory=PaperCircle() if trajectory == "paper" else None,
        q0=start,
        bounds=lo_hi,
        duration=duration,
        rate=rate,
        noise_std=noise,
        seed=seed,
        window=window,
        record_rate=record_rate,
        excitation=excitation,
    )
    if trajectory == "paper" and setup.task.dim != 2:
        raise InvalidArgument("--trajectory", "the paper's circle needs two task axes")
    check_bounds(setup, bounds)
    print_identifiability(setup.report)
    for warning in setup.warnings:
        console.print(f"[bold yellow]warning:[/] {warning}")
    used = setup.experiment.effective_settings.window
    if used != setup.experiment.settings.window:
        console.print(
            f"window {used:g} s: at least two control periods at {rate:g} Hz (asked "
            f"{setup.experiment.settings.window:g} s)"
        )
    live = start_views(setup.experiment, out, view, html, still, error_scale)
    simulation = with_progress(lambda progress: run_simulation(setup, progress, live))
    written = simulation.write(out)
    result = simulation.result
    finish_views(result, setup.experiment, out, live, not no_plots, html, svg, still, error_scale)
    console.print(
        f"sigma_min(Jhat) along the run: min {np.nanmin(result.sigma_min):.3g}, "
        f"final {result.sigma_min[-1]:.3g}"
    )
    for line in simulation.validation.lines():
        console.print(line)
    for line in limit_warnings(simulation.summary["joint_limits_exceeded"]):
        console.print(line)
    write_report_html(simulation, out)
    for motion in simulation.off_branch:
        console.print(f"the calibration moves {motion.line()} (off the measured chain)")
    from adaptkin.apps.predicted_lines import simulation_prediction

    console.print(simulation_prediction(setup, simulation, noise, out))
    urdfs = [name for name in written if name.endswith(".urdf")]
    console.print(
        f"wrote {out}/"
        + ", ".join(urdfs + ["identifiability.json", "validation.json", "report.html"])
    )


def write_report_html(simulation: object, out: Path) -> None:
    """``report.html`` of a simulation, and its joint-range warnings on the console."""
    from adaptkin.arms.simulation_report import simulation_report
    from adaptkin.views.report_html import write_report

    report = simulation_report(simulation)  # type: ignore[arg-type]
    write_report(report, out / "report.html")
    for line in report.range_warnings:
        console.print(f"held-out configurations outside the run's joint ranges: {line}")


def check_bounds(setup: ArmSetup, text: str | None) -> None:
    """``--bounds`` must hold the initial estimate (checked before anything prints)."""
    try:
        setup.experiment.controller()
    except InvalidArgument as error:
        if text is None or error.argument not in ("phi_initial", "bounds"):
            raise
        raise InvalidArgument(
            "--bounds", f"{text!r} does not hold the initial estimate ({error})"
        ) from None
