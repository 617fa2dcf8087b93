"""Simulated calibration logs of a UR5 with a perturbed geometry (seeded).

Writes to OUT (default ``ur5_logs``):

* ``true.urdf``: example-robot-data's UR5 with every joint origin on the ``tool0`` chain moved by
  N(0, 1 mm) per component (the "real" arm, unknown to the identification);
* ``train.csv``: 60 s at 200 Hz with 20 % timing jitter, 0.1 mm Gaussian noise per axis, 5 %
  dropped samples and 5 glitches of 1-3 cm lasting 2 samples;
* ``train_clean.csv``: the same samples without noise, dropouts or glitches;
* ``validate.csv``: a different 30 s excitation, noise and dropouts, no glitches (held out);
* ``validate_clean.csv``: the same held-out samples without noise or dropouts, so that a model's
  held-out error is its own (the noise of ``validate.csv`` alone gives about 0.17 mm RMS).

Run: ``python examples/make_ur5_log.py --out ur5_logs``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

Q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])  # [rad], away from the UR5's singularities
AMPLITUDE = 1.0  # peak joint excursion [rad]


def make_logs(out: Path, seed: int = 0, duration: float = 60.0, rate: float = 200.0) -> Path:
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    rng = np.random.default_rng(seed)
    phi_true = parameters.nominal + rng.normal(0.0, 1e-3, size=len(parameters))
    true_robot = parameters.apply(nominal, phi_true)
    out.mkdir(parents=True, exist_ok=True)
    write_calibrated_urdf(entry.urdf_path, out / "true.urdf", parameters.origins(true_robot.model))
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
    times = jittered_times(duration, rate, jitter=0.2, seed=seed + 1)
    q = excitation(times, Q0, AMPLITUDE, seed=seed + 2)
    simulate_log(true_robot, task, times, q, SensorModel(), seed=seed + 3).write(out / "train.csv")
    clean = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    simulate_log(true_robot, task, times, q, clean).write(out / "train_clean.csv")
    times_v = jittered_times(duration / 2, rate, jitter=0.2, seed=seed + 11)
    q_v = excitation(times_v, Q0, AMPLITUDE, seed=seed + 12)
    held_out = SensorModel(outliers=0)
    simulate_log(true_robot, task, times_v, q_v, held_out, seed=seed + 13).write(
        out / "validate.csv"
    )
    simulate_log(true_robot, task, times_v, q_v, clean).write(out / "validate_clean.csv")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("ur5_logs"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=60.0, help="[s]")
    parser.add_argument("--rate", type=float, default=200.0, help="[Hz]")
    args = parser.parse_args()
    folder = make_logs(args.out, args.seed, args.duration, args.rate)
    print(f"wrote {folder}/true.urdf, train.csv, train_clean.csv, validate.csv, validate_clean.csv")
    print("UR5 joints:", ",".join(get_robot("ur5").joints))
