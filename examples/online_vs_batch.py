"""The full model's online estimate over one simulated run of any URDF arm, beside the batch fit
of the whole run, within the run's joint range and over the held-out configurations, and when
the controller re-linearised and rebuilt its information.

``simulate --model full`` scores the online estimate on configurations drawn over the joints'
whole ranges, where weakly determined directions extrapolate; this also scores it on
configurations within the range the run covered (200 seeded draws), where the batch fit of the
run is at the noise's average. Printed every ``--every`` seconds: the online estimate's RMS
[mm] on both sets and whether a rebuild is in progress; at the end the batch fit's and the
ratios. Run (the arm of ``tests/data/test_odd_gantry.urdf``, where with ``--online-parameters
all`` seed 0 ends 1.3 times its batch fit held out and 8.5 times within the range)::

    python examples/online_vs_batch.py tests/data/test_odd_gantry.urdf tool --axes x,y,z --seed 0

``--rebuild-steps N`` and ``--min-interval S`` change the controller's
:class:`adaptkin.control.relinearization.RelinearizationSettings`; ``--online-parameters``
chooses what it estimates: ``identifiable`` (default, as ``simulate``) only the columns the
task identifies, ``all`` every selected parameter; ``--registration-postures 0`` starts the
controller at the nominal base instead of a registration of the tracker frame (the runs of
docs/full-geometry.md's table before session 9).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from adaptkin.arms.geometric_pipeline import run_geometry
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.model.robot import Robot


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("frame")
    parser.add_argument("--axes", default="x,y,z,rx,ry,rz")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=20.0, help="[s]")
    parser.add_argument("--rate", type=float, default=1000.0, help="[Hz]")
    parser.add_argument("--perturb", type=float, default=0.002, help="[m]")
    parser.add_argument("--perturb-angle", type=float, default=0.005, help="[rad]")
    parser.add_argument("--noise", type=float, default=1e-4, help="[m]")
    parser.add_argument("--every", type=float, default=1.0, help="[s]")
    parser.add_argument("--rebuild-steps", type=int, default=None, help="RelinearizationSettings")
    parser.add_argument(
        "--min-interval", type=float, default=None, help="[s] RelinearizationSettings"
    )
    parser.add_argument(
        "--online-parameters", default="identifiable", choices=("identifiable", "all")
    )
    parser.add_argument(
        "--registration-postures", type=int, default=12,
        help="static postures of the tracker registration the run starts from (0: none)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf)
    experiment = geometric_arm_experiment(
        robot, args.frame, args.axes, None, "full", True, True, None, args.perturb,
        args.perturb_angle, args.seed, args.duration, args.rate, args.noise,
        online_parameters=args.online_parameters,
        registration_postures=args.registration_postures,
    )  # fmt: skip
    changed = {k: v for k, v in (("rebuild_steps", args.rebuild_steps),
                                 ("min_interval", args.min_interval)) if v is not None}  # fmt: skip
    experiment = dataclasses.replace(
        experiment, relinearization=dataclasses.replace(experiment.relinearization, **changed)
    )
    controller = experiment.controller()
    rebuilding: list[bool] = []
    simulation = run_geometry(
        experiment, batch=False, controller=controller,
        callback=lambda t, q, theta: rebuilding.append(controller.rebuilding),
    )  # fmt: skip
    run = simulation.run
    geometry, task = experiment.geometry, experiment.task
    active = np.array([task.active(q) for q in run.q])
    rng = np.random.default_rng(1)
    within = np.array([task.configuration(rng.uniform(active.min(0), active.max(0)))
                       for _ in range(200)])  # fmt: skip
    held = simulation.held_out_q
    step = max(1, int(round(args.every * args.rate)))
    for k in sorted({*range(step, len(run.t), step), len(run.t) - 1}):
        print(f"t {run.t[k]:6.2f} s: online held out {held_out_rms(geometry, run.theta[k], run.theta_true, held) * 1e3:.4f} mm, "  # noqa: E501
              f"within the range {held_out_rms(geometry, run.theta[k], run.theta_true, within) * 1e3:.4f} mm"  # noqa: E501
              + (" (rebuilding)" if rebuilding[k] else ""))  # fmt: skip
    fit = fit_geometry(geometry, run.q, run.x, run.R if task.has_orientation else None)
    out = {}
    for name, configurations in (("held out", held), ("within the range", within)):
        online = held_out_rms(geometry, run.theta[-1], run.theta_true, configurations)
        batch = held_out_rms(geometry, fit.theta, run.theta_true, configurations)
        out[name], out[f"{name} online"] = online / batch, online
        print(f"{name}: online {online * 1e3:.4f} mm, batch on the run {batch * 1e3:.4f} mm, "
              f"ratio {online / batch:.2f}")  # fmt: skip
    print(f"{run.relinearizations} re-linearisations, {len(experiment.estimated_geometry.names)} "
          f"of {geometry.size} parameters estimated online")  # fmt: skip
    return out


if __name__ == "__main__":
    main()
