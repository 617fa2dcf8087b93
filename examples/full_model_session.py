"""A calibration session as a real cell leaves it: a joint log and a tracker export, two CSV files
on two clocks, for docs/calibrating-with-the-full-model.md.

A UR5 whose true geometry differs from its URDF in every joint origin (2 mm, 2 mrad) and joint
zero (5 mrad), carrying a marker 80 mm off the flange, moves through a multi-sine excitation
while

* its controller logs the joint angles at 500 Hz on the robot's clock (``joints.csv``: ``t`` [s]
  and one column per joint, plus a gripper the URDF lacks), and
* a motion-capture system, standing 1.5 m away and turned, exports the marker body's pose at
  120 Hz on its own clock, 20 ms late, in millimetres with a quaternion (``tracker.csv``:
  ``time, frame, x, y, z, qx, qy, qz, qw``), noise 0.1 mm and 1 mrad, 2 % dropouts (empty
  rows).

Three sessions are written (``calibration/``, ``validation/`` and ``moved/``, other seeds; in
``moved/`` the tracker stands elsewhere: moved by :data:`MOVE` in its own frame, the arm and the
marker unchanged), with the nominal URDF (``ur5.urdf``) and the truth (``truth.json``: the
tracker's pose of the URDF root, the marker, every parameter, and ``moved``: the root's pose
in the moved tracker's frame and the tracker's motion) to check the result against. Usage::

    python examples/full_model_session.py out/session [--duration 60]
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_bag import simulate_recording
from adaptkin.sim.simulated_log import SensorModel

FRAME = "tool0"
Q0 = [0.0, -1.2, 1.2, -1.5, -1.5, 0.0]
#: The tracker's pose of the URDF root: translation [m] and rotation vector [rad].
BASE_XYZ, BASE_ROTATION = [1.5, -0.4, 0.3], [0.1, -0.05, 1.2]
MARKER = [0.08, 0.0, 0.05]  # [m], in tool0
#: The tracker's motion before the ``moved`` session, ``xyz`` [m] and ``rpy`` [rad]: the pose
#: ``M`` that maps old tracker coordinates to new ones, so the root's pose becomes ``M T``.
MOVE = {"xyz": [0.25, -0.4, 0.05], "rpy": [0.0, 0.05, 0.6]}


def true_geometry(robot: Robot, seed: int = 0) -> tuple[GeometricModel, np.ndarray]:
    """The full model (base and marker included) and the true arm's parameters."""
    geometry = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True))
    rng = np.random.default_rng(seed)
    theta = np.zeros(geometry.size)
    for k, parameter in enumerate(geometry.parameters):
        if parameter.kind == "translation":
            theta[k] = rng.normal(0.0, 2e-3)
        elif parameter.kind == "rotation":
            theta[k] = rng.normal(0.0, 2e-3)
        elif parameter.kind == "offset":
            theta[k] = rng.normal(0.0, 5e-3)
        elif parameter.kind == "base":
            theta[k] = (BASE_XYZ + BASE_ROTATION)[parameter.axis]
        elif parameter.kind == "marker":
            theta[k] = MARKER[parameter.axis]
    return geometry, theta


def write_session(
    folder: Path, geometry: GeometricModel, theta: np.ndarray, duration: float, seed: int
) -> None:
    """``joints.csv`` and ``tracker.csv`` of one session (module docstring)."""
    robot = geometry.robot
    task = Task.create(robot, FRAME, "x,y,z", robot.one_dof_joint_names, square=False)
    clean = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    recording = simulate_recording(
        robot, task, Q0, 0.9, duration=duration, joint_rate=500.0, tracker_rate=120.0,
        latency=0.020, dropped=None, sensor=clean, orientation_noise=0.0, seed=seed,
    )  # fmt: skip
    truth = recording.aligned  # the measured joints at the tracker's true sample times
    q = robot.configurations(truth.joints, truth.q)
    x, R, _ = predict(geometry, theta, q)  # the marker in the tracker frame, the body's pose
    rng = np.random.default_rng(seed + 100)
    x = x + rng.normal(0.0, 1e-4, x.shape)
    folder.mkdir(parents=True, exist_ok=True)
    lines = [",".join(["t", *recording.joint_names])]
    samples = zip(recording.joint_times, recording.joint_positions, strict=True)
    lines += [",".join(f"{v:.9f}" for v in (t, *row)) for t, row in samples]
    (folder / "joints.csv").write_text("\n".join(lines) + "\n")
    lines = ["time,frame,x,y,z,qx,qy,qz,qw"]
    dropouts = rng.random(len(x)) < 0.02
    for k, (t, p, rotation) in enumerate(zip(recording.tracker_times, x, R, strict=True)):
        if dropouts[k]:
            lines.append(f"{t:.6f},{k},,,,,,,")
            continue
        quat = pin.Quaternion(rotation @ pin.exp3(rng.normal(0.0, 1e-3, 3))).coeffs()
        lines.append(",".join([f"{t:.6f}", str(k), *(f"{v * 1e3:.4f}" for v in p),
                               *(f"{v:.8f}" for v in quat)]))  # fmt: skip
    (folder / "tracker.csv").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--duration", type=float, default=60.0, help="[s] per session")
    args = parser.parse_args(argv)
    entry = get_robot("ur5")
    args.out.mkdir(parents=True, exist_ok=True)
    urdf = Path(shutil.copy(entry.urdf_path, args.out / "ur5.urdf"))
    geometry, theta = true_geometry(Robot.from_urdf(urdf))
    for name, seed in (("calibration", 1), ("validation", 2)):
        write_session(args.out / name, geometry, theta, args.duration, seed)
    base = geometry.base_pose(theta)
    motion = pin.SE3(pin.rpy.rpyToMatrix(*MOVE["rpy"]), np.array(MOVE["xyz"]))
    moved_base = motion * base
    moved = theta.copy()  # the base's parameters: translation, then the rotation vector
    for k, parameter in enumerate(geometry.parameters):
        if parameter.kind == "base":
            value = moved_base.translation if parameter.axis < 3 else pin.log3(moved_base.rotation)
            moved[k] = value[parameter.axis % 3]
    write_session(args.out / "moved", geometry, moved, args.duration, 3)
    truth = {
        "base": {
            "xyz": base.translation.tolist(),
            "rpy": pin.rpy.matrixToRpy(base.rotation).tolist(),
        },
        "marker": {"frame": FRAME, "xyz": MARKER},
        "theta": dict(zip(geometry.names, theta.tolist(), strict=True)),
        "latency_s": 0.020,
        "moved": {
            "base": {
                "xyz": moved_base.translation.tolist(),
                "rpy": pin.rpy.matrixToRpy(moved_base.rotation).tolist(),
            },
            "motion": MOVE,
        },
    }
    (args.out / "truth.json").write_text(json.dumps(truth, indent=2))
    print(f"wrote {args.out}/ur5.urdf, truth.json, calibration/, validation/ and moved/ "
          "(joints.csv, tracker.csv)")  # fmt: skip


if __name__ == "__main__":
    main()
