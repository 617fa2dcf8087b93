"""Convert TIAGo static-posture sessions (figaroh-examples' Qualisys files) to adaptkin logs.

Each output is adaptkin's static-posture log: header ``t,<joints>,x,y,z``, one row per posture,
``t`` the posture index (0.0, 1.0, ...), the eight joints ``torso_lift_joint`` [m] and
``arm_1_joint`` ... ``arm_7_joint`` [rad] (URDF names, checked against the URDF), and the chosen
point of the hand's rigid body in the tracker frame [m] (the Qualisys ``base_frame`` body, not
the URDF root frame: a fit estimates the frame). Where the files come from: docs/real-data.md::

    python examples/real/tiago_session_to_log.py OUT_DIR SESSION.csv [SESSION.csv ...] \\
        [--point 1] [--urdf tiago.urdf] [--base-body b]

(``--base-body b``: the Vicon and OptiTrack sessions' ``xb, ..., phizb`` columns, the pose of a
body on the mobile base; the point is then written in that body's frame.)

writes ``OUT_DIR/<session stem>.log.csv`` for each session and prints a line per file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from adaptkin.io.mocap import convert_static_postures
from adaptkin.model.robot import Robot

JOINTS = ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))


def default_urdf() -> Path:
    import importlib.metadata

    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "tiago_description" / "robots" / "tiago.urdf"


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("sessions", type=Path, nargs="+")
    parser.add_argument("--point", type=int, default=1, help="tracked point (x<k>,y<k>,z<k>)")
    parser.add_argument("--urdf", type=Path, default=None, help="default: example-robot-data's")
    parser.add_argument(
        "--base-body",
        default=None,
        help="suffix b of the base body's pose columns (xb, ..., phizb): the point in its frame",
    )
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf or default_urdf())
    missing = [j for j in JOINTS if j not in robot.one_dof_joint_names]
    if missing:
        parser.error(f"{robot.urdf_path} has no joints {missing}")
    written = []
    for source in args.sessions:
        target = args.out_dir / f"{source.stem}.log.csv"
        log = convert_static_postures(source, target, point=args.point, joints=JOINTS,
                                      base_body=args.base_body)  # fmt: skip
        span = np.ptp(log.x[log.measured], axis=0) * 1e3
        print(
            f"{target}: {len(log)} postures, {int(log.measured.sum())} measured, "
            f"point {args.point} spans {np.round(span, 1)} mm"
        )
        written.append(target)
    return written


if __name__ == "__main__":
    main()
