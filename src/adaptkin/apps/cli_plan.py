"""``adaptkin plan``: which postures to measure, and how accurate a calibration will be.

* ``--postures N``: N static postures among seeded candidates within the joint limits, by
  default D-optimal (``--criterion heldout``: I-optimal, the lowest predicted held-out error)
  (optionally free of self-collision), printed as CSV on standard output (header: the joint
  names; ``--csv FILE`` writes it to a file instead), with their predicted accuracy on standard
  error (:func:`adaptkin.calibration.posture_plan.plan_postures`);
* ``--prior K`` (full geometric model, D-optimal): the pseudo-Bayesian design, the mean log det
  over ``K`` seeded draws of the true geometry (errors of standard deviation ``--prior-length``
  [m] and ``--prior-angle`` [rad] per origin, scaled per kind as ``simulate --perturb``), and
  the predicted held-out error under that prior (:mod:`adaptkin.calibration.posture_prior`);
* ``--evaluate FILE``: the predicted accuracy of the configurations of a CSV whose header names
  the task's joints (a posture list, or a log's samples: a trajectory);
* ``--given FILE`` (with ``--postures N``): the ``N`` postures that best add to those already
  measured (a CSV as ``--evaluate``'s, e.g. the session's log), with the predicted accuracy of
  the given ones alone, with the plan, and with a random addition; ``--frames FILE`` (the
  session's calibration, ``--urdf`` its ``calibrated.urdf``) linearises the model there, its
  gravity compliances applied (their torques from ``--torques-urdf``, the URDF calibrated
  from); ``--compliance`` plans for a calibration that fits compliances too;
* ``--peer``: with ``--postures``, FIGAROH's posture selection beside adaptkin's on the same
  candidates (:mod:`adaptkin.apps.plan_peer`, ``bench`` extra).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import click
import numpy as np
from rich.console import Console

from adaptkin.apps.cli_common import library_errors, robot_options, torques_urdf_option
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

report = Console(stderr=True, soft_wrap=True)


def read_configurations(
    path: Path, robot: Robot, task: Task, option: str = "--evaluate"
) -> np.ndarray:
    """Full configurations (K, nq) from a CSV whose header names the task's joints (other
    columns ignored); errors name ``option``."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise InvalidArgument(option, f"{path} has no rows")
    missing = [j for j in task.joints if j not in rows[0]]
    if missing:
        raise InvalidArgument(
            option, f"{path} has no column for {', '.join(missing)} (header: "
            f"{', '.join(rows[0])})"
        )  # fmt: skip
    try:
        values = np.array([[float(row[j]) for j in task.joints] for row in rows])
    except (TypeError, ValueError) as error:
        raise InvalidArgument(option, f"{path}: a joint value is not a number ({error})") from None
    return robot.configurations(task.joints, values, task.q_locked)


@click.command()
@robot_options
@click.option(
    "--model",
    type=click.Choice(["translations", "offsets", "full"]),
    default="translations",
    show_default=True,
    help="parameter preset (translations alone: the translation model; otherwise the full "
    "geometric model, as identify/simulate --model)",
)
@click.option("--base", is_flag=True, help="the root's pose in the tracker frame is unknown")
@click.option("--marker", is_flag=True, help="the marker's position in the frame is unknown")
@click.option(
    "--compliance",
    is_flag=True,
    help="plan for a calibration with gravity compliances too (as identify --compliance; the "
    "URDF's inertias give the torques)",
)
@click.option("--postures", type=int, help="design this many static postures")
@click.option(
    "--criterion",
    type=click.Choice(["logdet", "heldout"]),
    default="logdet",
    show_default=True,
    help="posture design: predicted held-out error (I-optimal) or log det (D-optimal)",
)
@click.option(
    "--prior",
    type=int,
    default=0,
    show_default=True,
    help="design over this many draws of the true geometry (pseudo-Bayesian D-optimal; full "
    "geometric model; 0: at the nominal URDF)",
)
@click.option(
    "--prior-length",
    type=float,
    default=0.005,
    show_default=True,
    help="with --prior: std [m] of the true origins' translation errors (marker x4, base x10, "
    "as simulate --perturb)",
)
@click.option(
    "--prior-angle",
    type=float,
    default=0.005,
    show_default=True,
    help="with --prior: std [rad] of the true origins' rotation errors (joint offsets x2, base "
    "x10, as simulate --perturb-angle)",
)
@click.option(
    "--evaluate",
    "evaluate_path",
    type=click.Path(path_type=Path, exists=True),
    help="predict the accuracy of these configurations (CSV with the joints as header)",
)
@click.option(
    "--given",
    "given_path",
    type=click.Path(path_type=Path, exists=True),
    help="with --postures: postures already measured (CSV with the joints as header, e.g. the "
    "session's log), which the plan adds to",
)
@click.option(
    "--frames",
    "frames_path",
    type=click.Path(path_type=Path, exists=True),
    help="a calibration's frames.json (--urdf its calibrated.urdf): the base pose and marker "
    "the model is linearised at (full geometric model), and its gravity compliances",
)
@torques_urdf_option
@click.option("--noise", type=float, default=1e-4, show_default=True, help="position noise std [m]")
@click.option(
    "--orientation-noise",
    type=float,
    default=1e-3,
    show_default=True,
    help="orientation noise std [rad] (axes rx, ry, rz; full geometric model)",
)
@click.option("--candidates", type=int, default=2000, show_default=True)
@click.option("--held-out", type=int, default=200, show_default=True, help="configurations")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--collision", is_flag=True, help="drop candidates in self-collision (URDF geometry)")
@click.option(
    "--srdf", type=click.Path(path_type=Path), help="with --collision: pairs not to check"
)
@click.option("--csv", "csv_path", type=click.Path(path_type=Path), help="write the CSV here")
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="write a JSON report")
@click.option(
    "--peer",
    is_flag=True,
    help="compare with FIGAROH's selection (bench extra; its SOCP takes tens of seconds per few "
    "hundred candidates: use --candidates 300)",
)
@click.option("--peer-seeds", type=int, default=10, show_default=True, help="simulated fits")
@library_errors
def plan(
    robot_name: str | None,
    urdf: Path | None,
    package_dirs: tuple[Path, ...],
    frame: str | None,
    axes: str,
    joints: str | None,
    params: str | None,
    model: str,
    base: bool,
    marker: bool,
    compliance: bool,
    postures: int | None,
    criterion: str,
    prior: int,
    prior_length: float,
    prior_angle: float,
    evaluate_path: Path | None,
    given_path: Path | None,
    frames_path: Path | None,
    torques_urdf: Path | None,
    noise: float,
    orientation_noise: float,
    candidates: int,
    held_out: int,
    seed: int,
    collision: bool,
    srdf: Path | None,
    csv_path: Path | None,
    json_path: Path | None,
    peer: bool,
    peer_seeds: int,
) -> None:
    """Design static postures (--postures N) or predict the accuracy of given ones (--evaluate).

    The prediction: the standard deviation of every identified combination and the held-out
    position error (RMS over random configurations), from the information matrix of the
    identified combinations (docs/method.md, "Predicted accuracy and posture design").
    """
    from adaptkin.arms.setup import chain_joints, default_frame, load_robot
    from adaptkin.calibration.posture_plan import (
        evaluate_configurations,
        measurement_model,
        plan_postures,
        postures_csv,
    )

    if (postures is None) == (evaluate_path is None):
        raise InvalidArgument("--postures", "give either --postures N or --evaluate FILE")
    if given_path is not None and postures is None:
        raise InvalidArgument("--given", "adds postures to those given: use it with --postures N")
    if compliance and peer:
        raise InvalidArgument("--peer", "FIGAROH's selection has no compliances; drop one of "
                              "--compliance, --peer")  # fmt: skip
    if given_path is not None and peer:
        raise InvalidArgument("--peer", "compares designs from scratch; drop --given or --peer")
    frames = None
    if frames_path is not None:
        from adaptkin.calibration.frames_file import read_frames

        frames = read_frames(frames_path)
    robot = load_robot(robot_name, urdf, package_dirs)
    frame = default_frame(robot) if frame is None else frame
    joint_names = chain_joints(robot, frame) if joints is None else joints
    # a tracker measures a point: position by default (--axes x,y,z,rx,ry,rz for a pose tracker)
    task = Task.create(robot, frame, axes or "x,y,z", joint_names, square=False)
    selection = None if params is None else params.split(",")
    torques = None if torques_urdf is None else load_robot(urdf=torques_urdf)
    measurement = measurement_model(robot, task, model, base, marker, selection, None, frames,
                                    compliance, torques)  # fmt: skip
    rotation_noise = orientation_noise if measurement.orientation_rows else None
    if evaluate_path is not None:
        Q = read_configurations(evaluate_path, robot, task)
        prediction = evaluate_configurations(
            robot, task, measurement, Q, noise, rotation_noise, held_out, seed
        )
        for line in prediction.lines():
            report.print(line)
        if json_path is not None:
            json_path.write_text(json.dumps(prediction.to_dict(), indent=2))
        return
    if postures is None:  # not reached (checked above); narrows the type
        raise InvalidArgument("--postures", "give --postures N")
    checker = None
    if collision:
        from adaptkin.calibration.self_collision import SelfCollision

        checker = SelfCollision(robot, srdf)
        report.print(f"self-collision: {checker.pairs} pairs of collision geometries checked")
    given = None if given_path is None else read_configurations(given_path, robot, task, "--given")
    result = plan_postures(
        robot, task, measurement, postures, noise, rotation_noise, candidates, held_out, seed,
        checker, criterion, prior, prior_length, prior_angle, given,
    )  # fmt: skip
    text = postures_csv(result.joints, result.postures)
    if csv_path is not None:
        csv_path.write_text(text)
        report.print(f"wrote {csv_path}")
    else:
        click.echo(text, nl=False)
    kind = "I-optimal" if criterion == "heldout" else "D-optimal"
    if prior:
        kind = f"pseudo-Bayesian D-optimal ({prior} draws of the prior; mean log det)"
    added = f" added to the {result.given} given" if result.given else ""
    report.print(
        f"{postures} {kind} postures{added} of {candidates} candidates (greedy, then "
        f"{result.design.exchanges} Fedorov exchanges; log det {result.design.greedy_log_det:.4g}"
        f" -> {result.design.log_det:.4g})"
    )
    if result.given:
        alone = result.given_prediction
        report.print(
            f"the {result.given} given postures alone: "
            + (
                "they do not determine every combination"
                if alone is None
                else f"predicted held-out error {alone.held_out_rms * 1e3:.4g} mm"
            )  # fmt: skip
            + f"; with the plan (below, the whole set of {result.given + postures})"
        )
    for line in result.prediction.lines():
        report.print(line)
    report.print(
        f"the first {postures} candidates (a random {'addition' if result.given else 'plan'}): "
        f"predicted held-out error {result.random_prediction.held_out_rms * 1e3:.4g} mm"
    )
    if result.prior_held_out_rms is not None:
        report.print(
            f"predicted held-out error under the prior (other draws): "
            f"{result.prior_held_out_rms * 1e3:.4g} mm (at the nominal model: "
            f"{result.prediction.held_out_rms * 1e3:.4g} mm)"
        )
    summary = result.to_dict()
    if peer:
        from adaptkin.apps.plan_peer import compare_with_figaroh, comparison_lines

        rows = compare_with_figaroh(robot, task, model, base, marker, postures, noise, candidates,
                                    held_out, seed, peer_seeds, prior or 8)  # fmt: skip
        for line in comparison_lines(rows):
            report.print(line)
        summary["figaroh_comparison"] = rows
    if json_path is not None:
        json_path.write_text(json.dumps(summary, indent=2))
