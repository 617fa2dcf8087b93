"""Expected held-out error of the default and designed excitations, per seed (issue 16).

For each seed of an arm case (``adaptkin accuracy``'s cases and setup), the least-squares
estimate from every sample of a 10 s run at 1 kHz with noise ``sigma`` per axis has the expected
mean squared held-out position error ``sigma^2 tr(M F^-1)``, ``F = sum_k Y(q_k)^T Y(q_k)`` over
the desired joint motion's samples (every 10 ms, weighted by 10) and ``M`` the mean ``Y^T Y``
over the held-out configurations the study scores on (docs/method.md, "Predicted accuracy").
A single run's measured error scatters around this expectation; the ratio of the expectations
is what the excitation itself buys. Prints one line per seed: the expected error after 2 s and
10 s for each excitation, and the 10 s ratio default / designed.
Run: ``python examples/excitation_expected.py [--case ur5_pose6] [--seeds 5]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from adaptkin.arms.cases import arm_setup
from adaptkin.arms.held_out import held_out
from adaptkin.model.regressor import KinematicRegressor

parser = argparse.ArgumentParser()
parser.add_argument("--case", default="ur5_pose6")
parser.add_argument("--seeds", type=int, default=5)
parser.add_argument("--noise", type=float, default=1e-4, help="std per axis [m]")
args = parser.parse_args()

DURATION, STEP = 10.0, 0.01  # [s]: the study's run, and the sampling of the motion here
for seed in range(args.seeds):
    expected = {}
    for kind in ("default", "designed"):
        setup = arm_setup(args.case, duration=DURATION, noise_std=args.noise, seed=seed,
                          excitation=kind)  # fmt: skip
        task = setup.task
        regressor = KinematicRegressor(setup.nominal, setup.parameters, task)
        Y = np.array([
            regressor.evaluate(task.configuration(setup.trajectory.joint_sample(t)[0])).Y[
                task.position_rows
            ]
            for t in np.arange(0.0, DURATION, STEP)
        ])  # fmt: skip
        scorer = held_out(setup, seed=seed)
        M = np.einsum("kra,krb->ab", scorer.Y, scorer.Y) / scorer.Y.shape[0]
        errors = []
        for horizon in (2.0, DURATION):
            k = int(round(horizon / STEP))
            F = np.einsum("kra,krb->ab", Y[:k], Y[:k]) * (STEP * 1000.0)  # 1 kHz samples
            errors.append(args.noise * np.sqrt(np.trace(M @ np.linalg.inv(F))) * 1e3)
        expected[kind] = errors
    d, e = expected["default"], expected["designed"]
    print(f"{args.case} seed {seed}: expected held-out [mm] after 2 s / 10 s: default "
          f"{d[0]:.4f} / {d[1]:.4f}, designed {e[0]:.4f} / {e[1]:.4f}; "
          f"10 s ratio {d[1] / e[1]:.2f}", flush=True)  # fmt: skip
