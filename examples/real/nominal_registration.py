"""Held-out error of the nominal TIAGo model with only the tracker frame and marker offset fitted.

A sanity check of FIGAROH's "registration only" figure with a dozen lines of numpy: the joints
and the URDF geometry are nominal; fitted on the training session are the tracker frame
(rotation ``R``, translation ``t``: URDF root frame to tracker frame) and the marker point's
offset ``m`` in the tool frame, by Gauss-Newton least squares on

    x_k = R (p_k + Q_k m) + t        (p_k, Q_k: nominal tool-frame pose at posture k)

started from the Kabsch fit of the tool-frame origins. The error printed is the RMS, over the
postures, of the norm of the predicted minus measured position, on each session.

Inputs are static-posture sessions (figaroh-examples' layout) or adaptkin logs written from them
by ``tiago_session_to_log.py`` (header ``t,<joints>,x,y,z``); see ``docs/real-data.md``::

    python examples/real/nominal_registration.py TRAIN.csv TEST.csv [TEST2.csv ...] [--urdf U]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.io.mocap import read_static_postures
from adaptkin.model.robot import Robot

TOOL_FRAME = "wrist_ft_tool_link"


def default_urdf() -> Path:
    import importlib.metadata

    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "tiago_description" / "robots" / "tiago.urdf"


def read_any(path: Path, robot: Robot) -> MeasurementLog:
    """An adaptkin log (first column ``t``) or a static-posture session."""
    with open(path) as handle:
        first = handle.readline().split(",")[0].strip()
    if first == "t":
        return read_log(path, robot=robot)
    return read_static_postures(path, robot=robot)


def tool_poses(robot: Robot, log: MeasurementLog, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Nominal tool-frame positions (K, 3) and rotations (K, 3, 3) at the logged postures."""
    fid = robot.frame_id(frame)
    idx = [int(robot.model.joints[robot.joint_id(j)].idx_q) for j in log.joints]
    p, Q = np.zeros((len(log), 3)), np.zeros((len(log), 3, 3))
    for k in range(len(log)):
        q = robot.neutral()
        q[idx] = log.q[k]
        pin.framesForwardKinematics(robot.model, robot.data, q)
        p[k], Q[k] = robot.data.oMf[fid].translation, robot.data.oMf[fid].rotation
    return p, Q


def skew(v: np.ndarray) -> np.ndarray:
    """(K, 3) vectors to (K, 3, 3) cross-product matrices."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], -1),
            np.stack([v[:, 2], z, -v[:, 0]], -1),
            np.stack([-v[:, 1], v[:, 0], z], -1),
        ],
        1,
    )


def register(p, Q, x, iterations=50):
    """Least-squares R, t, m of x = R (p + Q m) + t (Gauss-Newton, left rotation increments)."""
    ok = np.all(np.isfinite(x), axis=1)
    p, Q, x = p[ok], Q[ok], x[ok]
    pc, xc = p - p.mean(0), x - x.mean(0)  # Kabsch start, m = 0
    U, _, Vt = np.linalg.svd(xc.T @ pc)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    t, m = x.mean(0) - R @ p.mean(0), np.zeros(3)
    for _ in range(iterations):
        v = p + np.einsum("kij,j->ki", Q, m)
        r = (v @ R.T + t - x).reshape(-1)
        J = np.concatenate(
            [-skew(v @ R.T), np.broadcast_to(np.eye(3), (len(x), 3, 3)), R @ Q], axis=2
        ).reshape(-1, 9)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        R, t, m = pin.exp3(step[:3]) @ R, t + step[3:6], m + step[6:]
        if np.linalg.norm(step) < 1e-13:
            break
    return R, t, m


def rms_mm(R, t, m, p, Q, x) -> tuple[float, float]:
    """RMS and max of the error norm [mm] over the measured postures."""
    e = (p + np.einsum("kij,j->ki", Q, m)) @ R.T + t - x
    norm = np.linalg.norm(e[np.all(np.isfinite(e), axis=1)], axis=1) * 1e3
    return float(np.sqrt(np.mean(norm**2))), float(norm.max())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("train", type=Path)
    parser.add_argument("test", type=Path, nargs="+")
    parser.add_argument("--urdf", type=Path, default=None, help="default: example-robot-data's")
    parser.add_argument("--tool-frame", default=TOOL_FRAME)
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf or default_urdf())
    train = read_any(args.train, robot)
    t0 = time.perf_counter()
    p, Q = tool_poses(robot, train, args.tool_frame)
    R, t, m = register(p, Q, train.x)
    elapsed = time.perf_counter() - t0
    rpy = pin.rpy.matrixToRpy(R)
    print(f"URDF {robot.urdf_path.name}; fitted on {args.train.name} ({len(train)} postures)")
    print(f"  tracker frame t = {np.round(t, 5)} m, rpy = {np.round(rpy, 5)} rad")
    print(f"  marker offset m = {np.round(m, 5)} m in {args.tool_frame}; fit {elapsed:.3f} s")
    out = {}
    for path in [args.train, *args.test]:
        log = read_any(path, robot)
        rms, worst = rms_mm(R, t, m, *tool_poses(robot, log, args.tool_frame), log.x)
        role = "train" if path == args.train else "test "
        print(f"  {role} {path.name:45s} n={len(log):3d}  RMS {rms:5.2f} mm  max {worst:5.2f} mm")
        out[path.name] = rms
    return out


if __name__ == "__main__":
    main()
