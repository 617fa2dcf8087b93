"""Expected and measured held-out error of the full model's excitations, per seed (issue 16).

For each seed of ``adaptkin accuracy``'s ``ur5_full`` case (its arm, task, preset, true arm and
held-out configurations) and each excitation (default, designed, active), one 10 s run at 1 kHz
with noise ``sigma`` per axis. Printed per run: the online estimate's held-out position RMS
against the true arm at the end (the study's figure), that of the batch fit of the full model on
the run's own samples (:func:`adaptkin.calibration.geometric_fit.fit_geometry`), and the expected
one, ``sigma sqrt(tr(M F^-1))``, with ``F = sum_k A(q_k)^T A(q_k)`` over the run's samples and
``M = mean_h J_h^T J_h`` over the held-out configurations, both at the true arm on the
identified columns (``A`` whitened as the estimator weighs its rows, ``J`` its position rows;
docs/method.md, "Designed and active excitation"). A run's measured error scatters around its
expectation; the ratio of expectations is what the excitation itself buys. For the active
excitation, also how many of its segments deviated from the design, by how much
(``max |d_i|``), and how close the design comes to the velocity and acceleration limits (its
peak per joint over the limit, the range over the joints).
``--perturb`` and ``--perturb-angle`` scale the true arm's perturbation (default the case's,
5 mm and 5 mrad: :func:`adaptkin.arms.geometric_setup.perturbation`).
Run: ``python examples/excitation_expected_full.py [--seeds 3] [--duration 10]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from adaptkin.arms.cases import CASES, GEOMETRIC_CASES
from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.arms.geometric_pipeline import HELD_OUT, HELD_OUT_SEED
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations

parser = argparse.ArgumentParser()
parser.add_argument("--seeds", type=int, default=3)
parser.add_argument("--duration", type=float, default=10.0, help="[s]")
parser.add_argument("--noise", type=float, default=1e-4, help="std per axis [m]")
parser.add_argument("--perturb", type=float, default=0.005, help="true arm's translations [m]")
parser.add_argument("--perturb-angle", type=float, default=0.005, help="and angles [rad]")
args = parser.parse_args()

CASE = "ur5_full"
robot_name, frame, axes, joints = CASES[CASE]
nominal = load_robot(robot_name)
for seed in range(args.seeds):
    line = []
    for kind in ("default", "designed", "active"):
        experiment = geometric_arm_experiment(
            nominal, frame, axes, joints, GEOMETRIC_CASES[CASE], seed=seed,
            duration=args.duration, noise_std=args.noise, excitation=kind, perturb=args.perturb,
            perturb_angle=args.perturb_angle,
        )  # fmt: skip
        run = experiment.run()
        geometry, truth, task = experiment.geometry, experiment.theta_true, experiment.task
        Q = random_configurations(nominal, task, HELD_OUT, seed + HELD_OUT_SEED)
        online = held_out_rms(geometry, run.theta[-1], truth, Q)
        fit = fit_geometry(geometry, run.q, run.x, run.R if task.has_orientation else None)
        batch = held_out_rms(geometry, fit.theta, truth, Q)
        # the information of the run's samples and the held-out weight, at the true arm
        own = experiment.estimated_geometry
        info = GeometricInformation(own, task, experiment.orientation_weight, seed=seed)
        info.relinearize(truth[experiment.columns])
        A = info.jacobians(np.array([task.active(q) for q in run.q]))  # identified columns
        F = np.einsum("kmi,kmj->ij", A, A)
        J = info.jacobians(np.array([task.active(q) for q in Q]))[
            :, : sum(r < 3 for r in info.rows)
        ]
        M = np.einsum("kmi,kmj->ij", J, J) / len(Q)
        expected = args.noise * np.sqrt(np.trace(np.linalg.solve(F, M)))
        line.append(f"{kind} {online * 1e3:.4f} / {batch * 1e3:.4f} / {expected * 1e3:.4f}")
        if kind == "active":  # how far it deviated from the design
            sizes = np.array([size for _, size, _ in experiment.excitation.chosen])  # [rad]
            line.append(
                f"active deviations: {np.count_nonzero(sizes)} of {sizes.size} segments, "
                f"largest {sizes.max():.3f} rad, median {np.median(sizes):.3f} rad"
            )
            # how much of the limits the design (the active one's base) already uses
            base, limits = experiment.excitation.base, experiment.excitation.limits
            motion = [base.joint_motion(t) for t in np.arange(0.0, args.duration, 0.01)]
            speed = np.abs([m[1] for m in motion]).max(axis=0) / limits.velocity
            accel = np.abs([m[2] for m in motion]).max(axis=0) / limits.acceleration
            line.append(
                f"design's peak per joint / limit: speed {speed.min():.2f}-{speed.max():.2f}, "
                f"acceleration {accel.min():.2f}-{accel.max():.2f}"
            )
    print(f"{CASE} seed {seed}: held-out [mm] online / batch / expected: " + "; ".join(line),
          flush=True)  # fmt: skip
