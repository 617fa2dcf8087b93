"""A ROS bag to a calibration log from Python (docs/ros.md, section 6).

A simulated recording of a UR5 (joint states at 200 Hz, a tracker's pose at 60 Hz, 37 ms late)
is written as a ROS 2 MCAP bag ``calib`` in the current folder (or the folder given), then read,
aligned (latency estimated) and written as the CSV log ``calib.csv``.

    python examples/ros_bag_from_python.py [FOLDER]
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from adaptkin.arms.setup import chain_joints
from adaptkin.calibration.latency import align_recording
from adaptkin.io.alignment import timed_streams
from adaptkin.io.rosbag import read_bag
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_bag import simulate_recording, write_bag

folder = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
folder.mkdir(parents=True, exist_ok=True)
os.chdir(folder)
robot = Robot.from_catalogue("ur5")
task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
if not Path("calib").exists():  # the robot's recording (here simulated, nominal arm)
    recording = simulate_recording(robot, task, np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), 0.8,
                                   duration=10.0, dropped=None, seed=5)  # fmt: skip
    write_bag("calib", recording, "mcap", "pose")

bag = read_bag("calib", "/joint_states", "/tracker/pose", "position", robot=robot)
streams = timed_streams(bag, robot)  # cleaned, gaps found, interpolant built
log, alignment = align_recording(robot, "tool0", streams)  # latency estimated (or latency=...)
print("\n".join(alignment.lines()))
log.write("calib.csv")  # a MeasurementLog, as read_log gives
