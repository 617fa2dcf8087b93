"""``adaptkin paper`` and ``adaptkin simulate``: simulated identification runs.

Both write into ``--out``: ``run.npz`` (schema in :mod:`adaptkin.sim.run_result`), the paper's
figures as PNG and ``summary.json``; ``simulate`` also writes what
:class:`adaptkin.arms.pipeline.ArmSimulation` holds (identifiability, calibrated and true URDFs,
validation).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from adaptkin.apps.cli_common import (
    console,
    finish_views,
    library_errors,
    parse_floats,
    print_identifiability,
    robot_options,
    run_and_write,
    start_views,
    with_common,
    with_progress,
)
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.trajectories import PaperCircle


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
) -> None:
    """Run the paper's 2-link experiment (Sec. V)."""
    experiment = paper_experiment(duration=duration, rate=rate, noise_std=noise, seed=seed)
    run_and_write(experiment, out, plots=not no_plots, view=view, html=html, svg=svg)


def parse_bounds(text: str | None) -> tuple[float, float] | None:
    """``"LO:HI"`` [m] -> ``(lo, hi)``, or None."""
    if text is None:
        return None
    lo_hi = parse_floats(text.replace(":", ","), "--bounds")
    if lo_hi is None or lo_hi.size != 2:
        raise InvalidArgument("--bounds", f"expected LO:HI, got {text!r}")
    return float(lo_hi[0]), float(lo_hi[1])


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
    excitation: str,
    q0: str | None,
    bounds: str | None,
    paper_stack: bool,
    information: str,
    model: str,
    base: bool,
    marker: bool,
    perturb_angle: float,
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
    from adaptkin.arms.pipeline import prepare_simulation, run_simulation
    from adaptkin.arms.setup import load_robot

    nominal = load_robot(robot_name, urdf, package_dirs)
    if model != "translations" or base or marker:
        simulate_full_model(
            nominal, frame, axes, joints, params, model, base, marker, perturb, perturb_angle,
            duration, rate, noise, seed, out, excitation,
        )  # fmt: skip
        return
    true_robot = None if true_urdf is None else Robot.from_urdf(true_urdf, package_dirs)
    start = parse_floats(q0, "--q0")
    lo_hi = parse_bounds(bounds)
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
        excitation=excitation,
    )
    if trajectory == "paper" and setup.task.dim != 2:
        raise InvalidArgument("--trajectory", "the paper's circle needs two task axes")
    print_identifiability(setup.report)
    live = start_views(setup.experiment, out, view, html)
    simulation = with_progress(lambda progress: run_simulation(setup, progress, live))
    written = simulation.write(out)
    result = simulation.result
    finish_views(result, setup.experiment, out, live, plots=not no_plots, html=html, svg=svg)
    console.print(
        f"sigma_min(Jhat) along the run: min {np.nanmin(result.sigma_min):.3g}, "
        f"final {result.sigma_min[-1]:.3g}"
    )
    for line in simulation.validation.lines():
        console.print(line)
    urdfs = [name for name in written if name.endswith(".urdf")]
    console.print(f"wrote {out}/" + ", ".join(urdfs + ["identifiability.json", "validation.json"]))


def simulate_full_model(
    nominal: Robot,
    frame: str | None,
    axes: str,
    joints: str | None,
    params: str | None,
    model: str,
    base: bool,
    marker: bool,
    perturb: float,
    perturb_angle: float,
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    excitation: str = "default",
) -> None:
    """``simulate --model offsets|full`` (:func:`adaptkin.arms.geometric_pipeline.
    simulate_geometry`)."""
    from adaptkin.arms.geometric_pipeline import simulate_geometry

    console.print(f"full geometric model ({model}{', base' if base else ''}"
                  f"{', marker' if marker else ''}): re-linearised online estimation")  # fmt: skip
    simulation = with_progress(
        lambda progress: simulate_geometry(
            nominal, frame, axes, joints, model, base, marker,
            None if params is None else params.split(","), perturb, perturb_angle, duration,
            rate, noise, seed, excitation=excitation,
        )
    )  # fmt: skip
    written = simulation.write(out)
    for line in simulation.lines():
        console.print(line)
    console.print(f"wrote {out}/" + ", ".join(written))
