"""Where the measured held-out error of a posture design exceeds the nominal prediction (UR5).

UR5 ``tool0``, full model with the marker, 300 seeded candidates, 0.1 mm noise; adaptkin's
D-optimal design at the nominal URDF and FIGAROH's Detmax on the same information (``bench``
extra), N postures. For true errors of a given scale (5, 0.5, 0.05 mm / mrad per origin, the
simulation's law), over seeded true arms: the measured held-out error of ``fit_geometry``
(RMS over seeds), the same fit on noise-free data (its largest error: the fit's own bias), the
fit restarted from its solution with a tighter tolerance (largest change of the error: whether
the fit had converged), how many columns the fit identifies, the prediction at the nominal
model and the prediction at each true arm (RMS over seeds). Prints one line per design and
scale. Run: ``python examples/plan_excess_ur5.py [--seeds 20] [--postures 30]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from adaptkin.apps.plan_peer import figaroh_detmax
from adaptkin.arms.geometric_setup import perturbation
from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.information import (
    GeometricJacobian,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import candidate_postures, d_optimal_design
from adaptkin.calibration.posture_plan import held_out_configurations, measurement_model
from adaptkin.model.task import Task

parser = argparse.ArgumentParser()
parser.add_argument("--seeds", type=int, default=20)
parser.add_argument("--postures", type=int, default=30)
args = parser.parse_args()

noise = 1e-4
robot = load_robot("ur5")
task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
model = measurement_model(robot, task, "full", False, True)
geometry = model.geometry
Q_cand = candidate_postures(robot, task, 300, 0)
Q_held = held_out_configurations(robot, task, 200, 0)
A = model.jacobians(Q_cand)
columns = structural_columns(A)
B = information_blocks(A, columns, noise)
designs = {
    "adaptkin": d_optimal_design(B, args.postures, seed=0).indices,
    "figaroh-detmax": np.array(figaroh_detmax(B, args.postures, 0)[0]),
}
settings = FitSettings(outlier_threshold=None)
tight = FitSettings(outlier_threshold=None, max_iterations=200, tolerance=1e-15)
print(f"ur5 tool0, full + marker, N = {args.postures}, noise 0.1 mm, {args.seeds} seeds; "
      f"{len(columns)} combinations identified at the nominal model")  # fmt: skip
for scale in (5e-3, 5e-4, 5e-5):
    for name, chosen in designs.items():
        Q = Q_cand[chosen]
        nominal = predict_accuracy(model, Q, noise, Q_held, columns).held_out_rms
        measured, bias, restart, identified, at_truth = [], [], [], [], []
        for seed in range(args.seeds):
            theta = perturbation(geometry, scale, scale, seed)
            x, _, _ = predict(geometry, theta, Q)
            noisy = x + np.random.default_rng(seed + 31337).normal(0.0, noise, x.shape)
            fit = fit_geometry(geometry, Q, noisy, settings=settings, statistics=False)
            e = held_out_rms(geometry, fit.theta, theta, Q_held)
            again = fit_geometry(geometry, Q, noisy, settings=tight, theta0=fit.theta,
                                 statistics=False)  # fmt: skip
            exact = fit_geometry(geometry, Q, x, settings=settings, statistics=False)
            measured.append(e)
            restart.append(abs(held_out_rms(geometry, again.theta, theta, Q_held) - e))
            bias.append(held_out_rms(geometry, exact.theta, theta, Q_held))
            identified.append(len(fit.identified))
            truth = GeometricJacobian(geometry, theta)
            cols = structural_columns(truth.jacobians(Q_cand))
            at_truth.append(predict_accuracy(truth, Q, noise, Q_held, cols).held_out_rms)
        print(
            f"true errors {scale * 1e3:g} mm/mrad, {name}: measured "
            f"{np.sqrt(np.mean(np.square(measured))) * 1e3:.4f} mm; predicted at the nominal "
            f"model {nominal * 1e3:.4f} mm, at the true arms "
            f"{np.sqrt(np.mean(np.square(at_truth))) * 1e3:.4f} mm; fit identifies "
            f"{min(identified)}-{max(identified)} columns; noise-free fit's largest error "
            f"{max(bias) * 1e3:.2e} mm; restarted fit changes the error by at most "
            f"{max(restart) * 1e3:.1e} mm"
        )
