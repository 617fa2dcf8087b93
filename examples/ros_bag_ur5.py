"""Calibrate a UR5 from ROS bags: a simulated recording with a late tracker, in three bag formats.

A perturbed UR5 (joint-origin translations moved by 2 mm std) moves through a multi-sine for
30 s; its joint states are recorded at 200 Hz (none between 12 s and 12.5 s), a tracker samples
the tool at 60 Hz (0.1 mm noise, 3 % dropouts, 3 glitches) and stamps its messages 37 ms late.
The recording is written as a ROS 1 bag (``PoseStamped``), a ROS 2 sqlite3 bag (``TFMessage``,
child frame ``marker``) and a ROS 2 MCAP bag (``PointStamped``). For each, the latency is
estimated and the log aligned; the calibration (batch fit on absolute positions) is scored on a
held-out noise-free log of another motion, against the same calibration on the perfectly
aligned CSV log of the same tracker samples and on the bag aligned with the latency ignored.
Prints the figures of docs/ros.md. Run: ``python examples/ros_bag_ur5.py [OUT]``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.setup import perturbed_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.latency import align_recording
from adaptkin.calibration.log_identification import identify_from_log, validate_on_log
from adaptkin.io.alignment import timed_streams
from adaptkin.io.logs import MeasurementLog
from adaptkin.io.rosbag import read_bag
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_bag import simulate_recording, write_bag
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ur5_bags_"))
out.mkdir(parents=True, exist_ok=True)
entry = get_robot("ur5")
nominal = Robot.from_urdf(entry.urdf_path)
task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
true_robot, _ = perturbed_robot(nominal, parameters, 2e-3, seed=3)
q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])
recording = simulate_recording(
    true_robot, task, q0, 0.8, duration=30.0, latency=0.037, dropped=(12.0, 12.5),
    sensor=SensorModel(noise_std=1e-4, dropout=0.03, outliers=3), seed=5,
)  # fmt: skip
times = jittered_times(10.0, 50.0, seed=11)
held_out = simulate_log(true_robot, task, times, excitation(times, q0, 0.8, seed=11),
                        SensorModel(0.0, 0.0, 0), seed=12)  # fmt: skip


def held_out_rms(log: MeasurementLog) -> float:
    phi = identify_from_log(nominal, parameters, task, log).calibrated
    return validate_on_log(nominal, parameters, task, {"c": phi}, held_out)["c"]["rms"]


formats = {"ros1": ("pose", None), "sqlite3": ("tf", "marker"), "mcap": ("point", None)}
print(f"{len(recording.joint_times)} joint states, {len(recording.tracker_times)} tracker samples")
for storage, (message, child) in formats.items():
    path = out / ("ur5.bag" if storage == "ros1" else f"ur5_{storage}")
    if not path.exists():
        write_bag(path, recording, storage, message)
    bag = read_bag(path, "/joint_states", "/tracker/pose", "position", child, nominal)
    streams = timed_streams(bag, nominal)
    log, alignment = align_recording(nominal, "tool0", streams)
    print(f"{storage:8s} {path.name}: latency {alignment.latency * 1e3:.4f} +- "
          f"{alignment.latency_std * 1e3:.4f} ms (true 37 ms); {alignment.used} of "
          f"{alignment.measurements} measurements aligned, {alignment.dropped_in_gaps} dropped in "
          f"the joint-state gap")  # fmt: skip
kept = alignment.kept
aligned = recording.aligned
same = MeasurementLog(aligned.t[kept], aligned.joints, aligned.q[kept], aligned.axes,
                      aligned.x[kept])  # fmt: skip
unaligned, _ = align_recording(nominal, "tool0", streams, latency=0.0)
late, _ = align_recording(nominal, "tool0", streams, latency=alignment.latency + 1e-3)
nominal_rms = validate_on_log(nominal, parameters, task, {"n": parameters.nominal}, held_out)
rms = {
    "bag (latency estimated)": held_out_rms(log),
    "aligned CSV, same samples": held_out_rms(same),
    "aligned CSV, all samples": held_out_rms(aligned),
    "bag, latency 1 ms off": held_out_rms(late),
    "bag, latency ignored (0)": held_out_rms(unaligned),
}
print(f"held-out RMS [mm] (noise-free held-out log): nominal {nominal_rms['n']['rms'] * 1e3:.4f}")
for name, value in rms.items():
    print(f"  {name:28s} {value * 1e3:.4f}")
ratio = rms["bag (latency estimated)"] / rms["aligned CSV, same samples"]
print(f"bag / aligned CSV (same samples): {ratio:.3f}")
print(f"bags in {out}")
