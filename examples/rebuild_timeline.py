"""The full model's online estimate over one seeded ``ur5_full`` run, beside the batch fit of the
samples up to the same times, and when the controller rebuilt its information.

The run is the one ``adaptkin accuracy --cases ur5_full --noise-levels 0.1`` makes for a seed
and an excitation (UR5, 6-D pose task, the full model, 1 kHz, 0.1 mm and 1 mrad noise). Printed:

* every ``--every`` seconds, the held-out RMS [mm] of the online estimate ``theta(t)`` against
  the true arm (200 configurations within the joint limits, as the accuracy rows) and, with
  ``--prefixes``, that of :func:`adaptkin.calibration.geometric_fit.fit_geometry` on the
  samples up to ``t``;
* each rebuild of the information (:attr:`GeometricController.rebuilding`): when it started
  and ended [s] and the reservoir points it started from;
* the end: online, batch on the whole run, and their ratio (the accuracy row's
  ``heldout_rms_ratio``).

``--rebuild-steps N`` and ``--chunk N`` set :class:`adaptkin.control.relinearization.
RelinearizationSettings`; ``--rebuild-steps 1000000000`` gives the rule before
``rebuild_steps`` existed (``chunk`` points a step, however many the reservoir holds).
``--online-parameters all`` has the controller estimate every parameter but ``world_joint.*``
(the default before session 9, under which ``rebuild_steps`` was chosen; docs/full-geometry.md)
instead of the identified columns only. Run::

    python examples/rebuild_timeline.py --seed 0 --excitation designed --prefixes
    python examples/rebuild_timeline.py --seed 0 --excitation designed --rebuild-steps 1000000000
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from adaptkin.arms.cases import CASES, GEOMETRIC_CASES
from adaptkin.arms.geometric_pipeline import HELD_OUT, HELD_OUT_SEED
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.control.relinearization import RelinearizationSettings

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--excitation", default="designed", choices=("default", "designed"))
parser.add_argument("--duration", type=float, default=10.0, help="[s]")
parser.add_argument("--rate", type=float, default=1000.0, help="[Hz]")
parser.add_argument("--every", type=float, default=0.5, help="time between scores [s]")
parser.add_argument("--rebuild-steps", type=int, default=RelinearizationSettings.rebuild_steps)
parser.add_argument("--chunk", type=int, default=RelinearizationSettings.chunk)
parser.add_argument("--prefixes", action="store_true", help="also fit the samples up to each t")
parser.add_argument("--online-parameters", default="identifiable", choices=("identifiable", "all"))
args = parser.parse_args()

robot_name, frame, axes, joints = CASES["ur5_full"]
nominal = load_robot(robot_name)
settings = RelinearizationSettings(chunk=args.chunk, rebuild_steps=args.rebuild_steps)
experiment = geometric_arm_experiment(
    nominal, frame, axes, joints, GEOMETRIC_CASES["ur5_full"], seed=args.seed,
    duration=args.duration, rate=args.rate, noise_std=1e-4, excitation=args.excitation,
    relinearization=settings, online_parameters=args.online_parameters,
)  # fmt: skip
rebuilds: list[list[float]] = []  # [start s, end s (NaN: still running), reservoir points]


def watched() -> Any:
    """The experiment's controller, its step noting when a rebuild starts and ends."""
    controller = type(experiment).controller(experiment)
    step = controller.step

    def noted(t: float, *rest: Any) -> np.ndarray:
        was = controller.rebuilding
        tau = step(t, *rest)
        if controller.rebuilding and not was:
            rebuilds.append([t, float("nan"), controller.reservoir_size])
        elif was and not controller.rebuilding:
            rebuilds[-1][1] = t
        return tau

    controller.step = noted  # type: ignore[method-assign]
    return controller


twin = dataclasses.replace(experiment)
twin.controller = watched  # type: ignore[method-assign]
run = twin.run()
geometry, truth = experiment.geometry, experiment.theta_true
Q = random_configurations(nominal, experiment.task, HELD_OUT, args.seed + HELD_OUT_SEED)
fit_settings = FitSettings(orientation_weight=experiment.orientation_weight)


def batch_mm(n: int) -> float:
    """Held-out RMS [mm] of the batch fit of the first ``n`` samples."""
    fit = fit_geometry(geometry, run.q[:n], run.x[:n], run.R[:n], fit_settings)
    return held_out_rms(geometry, fit.theta, truth, Q) * 1e3


print(f"ur5_full seed {args.seed} {args.excitation}, chunk {args.chunk}, "
      f"rebuild_steps {args.rebuild_steps}")  # fmt: skip
stride = max(1, int(round(args.every * args.rate)))
for k in range(stride, run.t.size, stride):
    online_k = held_out_rms(geometry, run.theta[k], truth, Q) * 1e3
    line = f"t {run.t[k]:5.2f} s: online {online_k:.4f} mm"
    if args.prefixes:
        line += f", batch of the samples so far {batch_mm(k + 1):.4f} mm"
    print(line)
for start, end, points in rebuilds:
    print(f"rebuild from {int(points)} points: {start:.3f} s -> {end:.3f} s")
online = held_out_rms(geometry, run.theta[-1], truth, Q) * 1e3
batch = batch_mm(run.t.size)
print(f"end: online {online:.4f} mm, batch {batch:.4f} mm, online / batch {online / batch:.2f}")
