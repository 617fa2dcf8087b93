r"""Does a calibration still hold? A calibrated URDF and its ``frames.json`` scored on a new log,
nothing fitted (``adaptkin check``).

For each measured sample ``k`` of the log, the calibration predicts the marker in the tracker
frame and, for 6-D pose logs, the task frame's orientation there,

.. math::  \hat x_k = R_b\,({}^oM_f(q_k)\, m) + t_b, \qquad \hat R_k = R_b\, {}^oR_f(q_k),

with ``oMf`` the task frame's pose in the URDF root from Pinocchio on the calibrated URDF,
``(R_b, t_b)`` the base pose and ``m`` the marker of ``frames.json``
(:mod:`adaptkin.calibration.frames_file`), as :mod:`adaptkin.model.geometric_model` defines
them; with the gravity compliances of a ``frames.json`` that has them, at the deflected
configurations ``q_k + c tau_g(q_k)`` (:mod:`adaptkin.model.compliance`; the torques from the
URDF they refer to when it is given, else from the calibrated URDF, with a note). Reported
(:class:`CalibrationCheck`): the position errors ``|x_k - \hat x_k|`` [m] as RMS, maximum and
RMS per axis; for pose logs the orientation errors ``|log3(R_k \hat R_k^T)|``
[rad]; the worst samples; and, given the calibration's own log, the joints this log moves
beyond the range the calibration was learned on
(:func:`adaptkin.calibration.joint_ranges.range_warnings`). A check far above the tracker's
noise with a moved tracker is repaired by re-registering (``identify --frames ... --params
'base.*'``); one that grows only outside the learned range, by calibrating there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.calibration.frames_file import Frames
from adaptkin.calibration.geometric_identification import log_arrays
from adaptkin.calibration.geometric_validation import orientation_errors
from adaptkin.calibration.joint_ranges import joint_ranges, range_warnings
from adaptkin.calibration.result_checks import torques_note
from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.compliance import deflect, gravity_torques
from adaptkin.model.robot import Robot

__all__ = ["CalibrationCheck", "check_calibration"]


@dataclass
class CalibrationCheck:
    """What :func:`check_calibration` found (module docstring).

    Attributes:
        samples: Measured samples scored.
        rms_m, max_m: RMS and largest position error [m].
        axis_rms_m: RMS of the error per tracker axis x, y, z (3,) [m].
        orientation_rms_rad, orientation_max_rad: Orientation errors [rad] (pose logs; else
            None).
        worst: The largest position errors: ``(t [s], error [m])``, largest first.
        range_warnings: Joints moved beyond the reference log's range (empty without one).
        notes: What else to know (the compliances' torques taken from another URDF).
    """

    samples: int
    rms_m: float
    max_m: float
    axis_rms_m: np.ndarray
    orientation_rms_rad: float | None = None
    orientation_max_rad: float | None = None
    worst: list[tuple[float, float]] = field(default_factory=list)
    range_warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The printed summary."""
        x, y, z = (1e3 * v for v in self.axis_rms_m)
        out = [
            f"position error: RMS {self.rms_m * 1e3:.4f} mm, max {self.max_m * 1e3:.4f} mm over "
            f"{self.samples} samples (per axis x {x:.4f}, y {y:.4f}, z {z:.4f} mm)"
        ]
        if self.orientation_rms_rad is not None:
            assert self.orientation_max_rad is not None
            out.append(f"orientation error: RMS {self.orientation_rms_rad * 1e3:.4f} mrad, "
                       f"max {self.orientation_max_rad * 1e3:.4f} mrad")  # fmt: skip
        out.append("largest: " + ", ".join(f"t {t:g} s {e * 1e3:.3f} mm" for t, e in self.worst))
        out += [f"WARNING: outside the calibration's joint range: {w}" for w in self.range_warnings]
        out += [f"note: {n}" for n in self.notes]
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (SI units)."""
        return {
            "samples": self.samples,
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "axis_rms_m": [float(v) for v in self.axis_rms_m],
            "orientation_rms_rad": self.orientation_rms_rad,
            "orientation_max_rad": self.orientation_max_rad,
            "worst": [{"t_s": t, "error_m": e} for t, e in self.worst],
            "range_warnings": list(self.range_warnings),
            "notes": list(self.notes),
        }


def check_calibration(
    robot: Robot,
    frames: Frames,
    log: MeasurementLog,
    reference: MeasurementLog | None = None,
    worst: int = 5,
    torques: Robot | None = None,
) -> CalibrationCheck:
    """Score the calibration ``robot`` (its calibrated URDF) and ``frames`` on ``log``.

    Args:
        robot: The calibrated robot.
        frames: Its ``frames.json`` (base pose, marker and the marker's frame).
        log: The log to check on (positions ``x, y, z`` [m] in the tracker frame; with
            ``rx, ry, rz``, the orientation too); the joints it logs, the others neutral.
        reference: The calibration's own log, for the joint-range warnings.
        worst: How many of the largest errors to list.
        torques: The URDF the compliances of ``frames`` refer to (default ``robot``).

    Raises:
        FrameNotFound: The marker's frame is not in the URDF.
        InvalidArgument: The log lacks x, y, z, or names a joint the robot lacks.
        LogFormatError: The log has no measured sample.
    """
    frame = robot.frame_id(frames.marker_frame)
    q, x, R = log_arrays(robot, log)
    if len(q) == 0:
        raise LogFormatError(str(log.path or "log"), ["no measured sample to check on"])
    base = pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), np.asarray(frames.base_xyz))
    marker = np.asarray(frames.marker_xyz, dtype=float)
    poses = [base * robot.frame_pose(qk, frame) for qk in deflected(robot, frames, q, torques)]
    error = x - np.array([pose.act(marker) for pose in poses])
    norms = np.linalg.norm(error, axis=1)
    times = log.t[log.measured]
    order = np.argsort(-norms)[:worst]
    check = CalibrationCheck(
        samples=len(q), rms_m=float(np.sqrt(np.mean(norms**2))), max_m=float(norms.max()),
        axis_rms_m=np.sqrt(np.mean(error**2, axis=0)),
        worst=[(float(times[k]), float(norms[k])) for k in order],
    )  # fmt: skip
    if R is not None:
        angles = orientation_errors(R, np.array([pose.rotation for pose in poses]))
        check.orientation_rms_rad = float(np.sqrt(np.mean(angles**2)))
        check.orientation_max_rad = float(angles.max())
    if reference is not None:
        joints = [j for j in log.joints if j in reference.joints]
        learned = joint_ranges(joints, reference.q[:, [reference.joints.index(j) for j in joints]])
        used = joint_ranges(joints, log.q[log.measured][:, [log.joints.index(j) for j in joints]])
        check.range_warnings = range_warnings(learned, used)
    note = torques_note(frames, (torques or robot).urdf_path)
    check.notes += [] if note is None else [note]
    return check


def deflected(robot: Robot, frames: Frames, q: np.ndarray, torques: Robot | None) -> np.ndarray:
    """``q`` (K, nq) deflected by the compliances of ``frames`` (itself without any), the
    gravity torques on ``torques`` (default ``robot``)."""
    if not frames.compliance:
        return q
    model = robot.model
    for joint in frames.compliance:
        if not model.existJointName(joint):
            raise InvalidArgument("frames", f"compliance of {joint!r}, a joint the URDF lacks")
    ids = [model.getJointId(j) for j in frames.compliance]
    tau = gravity_torques((torques or robot).model, q, ids)
    return deflect(model, q, ids, tau * np.array(list(frames.compliance.values())))
