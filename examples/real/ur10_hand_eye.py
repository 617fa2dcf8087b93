"""The full geometric model on real 6-D pose data: a UR10 with a camera on its flange.

figaroh-examples publishes one session of 23 static postures of a UR10, each with the 6-D pose
of a camera (rigid on the flange) in the frame of a fixed board: ``x1, y1, z1`` [m] and
``phix1, phiy1, phiz1`` (roll-pitch-yaw [rad], ``R = Rz Ry Rx``), and the six joints [rad]
(``examples/ur10/data/calibration.csv``; ``docs/real-data.md``, section 12, says where it is and
what its protocol freezes). With one session, the protocol's held-out evidence is a 5-fold split
of the rows: ``numpy.random.default_rng(0).permutation(23)`` cut by ``numpy.array_split`` into
5 folds (5, 5, 5, 4, 4 postures); each model is fitted on four folds and judged on the fifth,
the training frames carried over, and the errors of the 23 postures, each held out once, are
pooled: the RMS over postures of the position error norm [mm] and of the geodesic orientation
error ``|log3(R_measured^T R_model)|`` [deg], never mixed into one number.

The measured frame is ``tool0`` (the URDF's flange frame, below the fixed joints
``wrist_3-flange`` and ``flange-tool0``): ``base`` is the UR10's root in the board frame,
``marker`` the camera's origin in ``tool0``, and the camera's axes are turned from ``tool0``'s
by the rotations of ``flange-tool0``'s origin (the full model has them; the registration names
them). Models (each fitted by :func:`adaptkin.calibration.geometric_identification.
identify_geometry` on the training rows alone, no posture rejected by hand):

=====================  ============================================================================
``registration``       nominal joints: ``base.*``, ``marker.*``, ``flange-tool0.rx|ry|rz`` (12)
``offsets``            + every origin translation and joint offset on the chain (preset ``offsets``)
``full``               the library's default full model with base and marker, priors chosen by
                       cross-validation on the training rows, orientation rows at the given weight
=====================  ============================================================================

each at the orientation weights of ``--weights`` (default ``0.1,auto``: the library's stated
default, and the noise ratio estimated on each fold's training rows,
:func:`adaptkin.calibration.noise_ratio.estimate_orientation_weight`; a number is a stated
ratio [m/rad]: 0.5 is the weight of figaroh-examples' UR10 cost).

Usage::

    python examples/real/ur10_hand_eye.py URDF calibration.csv [--weights 0.1,auto,0.5]
        [--models registration,offsets,full] [--json out.json]

``URDF``: figaroh-examples' ``examples/ur10/urdf/ur10_robot.urdf`` (no meshes are loaded).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.calibration.geometric_validation import orientation_errors
from adaptkin.io.logs import MeasurementLog
from adaptkin.io.mocap import read_static_postures
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

FRAME = "tool0"
TOOL_JOINT = "flange-tool0"
#: sha256 of calibration.csv frozen by figaroh-examples' hand_eye_protocol.yaml (version 1)
SHA256 = "31d5a3d56cbb5ea3f69775a3f2620bbe31cb750e68c6a2258ed585c3f01cdfd6"
MODELS = ("registration", "offsets", "full")


def protocol_folds(count: int, k: int = 5, seed: int = 0) -> list[np.ndarray]:
    """The held-out rows of each fold: a seeded permutation cut into ``k`` parts (sorted)."""
    order = np.random.default_rng(seed).permutation(count)
    return [np.sort(part) for part in np.array_split(order, k)]


def rows(log: MeasurementLog, index: np.ndarray) -> MeasurementLog:
    return MeasurementLog(log.t[index], log.joints, log.q[index], log.axes, log.x[index], log.path)


def model_arguments(robot: Robot, model: str, frame: str, tool_joint: str) -> dict:
    """``identify_geometry`` keywords of a model of the module docstring."""
    turn = [f"{tool_joint}.r{a}" for a in "xyz"]
    if model == "registration":
        return {"params": ["base.*", "marker.*", *turn]}
    if model == "offsets":
        return {"params": [*preset_names(robot, frame, "offsets", True, True), *turn]}
    return {"model": "full"}


def pose_errors(robot, geometry, theta, log: MeasurementLog) -> tuple[np.ndarray, np.ndarray]:
    """Position error norms [mm] and geodesic orientation errors [deg] of ``log``'s rows,
    the model ``geometry`` at ``theta``."""
    q, x, R = log_arrays(robot, log)
    x_model, R_model, _ = predict(geometry, theta, q)
    return np.linalg.norm(x_model - x, axis=1) * 1e3, np.degrees(orientation_errors(R, R_model))


def least_determined(ident) -> tuple[str, float]:
    """The fitted translation parameter with the largest standard deviation [m]: the
    representative of the direction the training rows determine worst."""
    fit, parameters = ident.fit, ident.geometry.parameters
    translations = [k for k in fit.fitted if parameters[k].kind in ("translation", "base", "marker")
                    and parameters[k].axis < 3]  # fmt: skip
    k = max(translations, key=lambda j: fit.std[j])
    return ident.geometry.names[k], float(fit.std[k])


def held_out(
    robot: Robot, log: MeasurementLog, model: str, weight: float | str, frame: str = FRAME,
    tool_joint: str = TOOL_JOINT, prior_scales: tuple | None = None,
) -> dict:  # fmt: skip
    """The model fitted on each fold's training rows, judged on its held-out rows, pooled;
    ``prior_scales`` None: the library's choice by cross-validation."""
    position, orientation, folds = [], [], []
    start = time.perf_counter()
    for held in protocol_folds(len(log)):
        train = np.setdiff1d(np.arange(len(log)), held)
        options = model_arguments(robot, model, frame, tool_joint)
        if prior_scales is not None:
            options["prior_scales"] = prior_scales
        ident = identify_geometry(robot, frame, rows(log, train), compare=False,
                                  orientation_weight=weight, **options)  # fmt: skip
        p, o = pose_errors(robot, ident.geometry, ident.fit.theta, rows(log, held))
        position += list(p)
        orientation += list(o)
        folds.append({
            "held_out_rows": held.tolist(), "identified": len(ident.fit.identified),
            "fitted": len(ident.fit.fitted), "prior_scale": ident.prior_scale,
            "orientation_weight": ident.orientation_weight,
            "train_position_rms_mm": ident.fit.rms * 1e3,
            "weight_warning": any("orientation rows weighted" in w for w in ident.warnings),
            "condition": ident.fit.condition,
            "least_determined": least_determined(ident),
        })  # fmt: skip
    p, o = np.array(position), np.array(orientation)
    return {
        "model": model, "weight": weight, "position_rms_mm": float(np.sqrt(np.mean(p**2))),
        "position_max_mm": float(p.max()), "orientation_rms_deg": float(np.sqrt(np.mean(o**2))),
        "orientation_max_deg": float(o.max()), "folds": folds,
        "seconds": time.perf_counter() - start,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("data", type=Path, help="figaroh-examples' ur10 data/calibration.csv")
    parser.add_argument("--weights", default="0.1,auto", help="orientation weights [m/rad] or auto")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--frame", default=FRAME, help="measured frame")
    parser.add_argument(
        "--tool-joint", default=TOOL_JOINT, help="fixed joint whose origin turns the camera"
    )
    parser.add_argument(
        "--prior-scale",
        help="fix the prior scale (a number or 'none'); default: cross-validation on each fold",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    scales = None
    if args.prior_scale is not None:
        scales = (None,) if args.prior_scale == "none" else (float(args.prior_scale),)
    digest = hashlib.sha256(args.data.read_bytes()).hexdigest()
    robot = Robot.from_urdf(args.urdf)
    log = read_static_postures(args.data, robot=robot, orientation=True)
    check = "as the protocol froze" if digest == SHA256 else f"{digest} (NOT the protocol's)"
    print(f"{args.data.name}: {len(log)} postures, sha256 {check}")
    print("5-fold within one session (weaker than held-out sessions); every posture held out "
          "once; pooled RMS (max) of the position [mm] and orientation [deg] errors")  # fmt: skip
    results = []
    for model in args.models.split(","):
        for text in args.weights.split(","):
            weight: float | str = text if text == "auto" else float(text)
            result = held_out(robot, log, model, weight, args.frame, args.tool_joint, scales)
            results.append(result)
            used = sorted({round(f["orientation_weight"], 3) for f in result["folds"]})
            chosen = [f["prior_scale"] for f in result["folds"]]
            warned = sum(f["weight_warning"] for f in result["folds"])
            print(
                f"  {model:12s} weight {text:>4s}: position {result['position_rms_mm']:.3f} "
                f"({result['position_max_mm']:.1f}) mm, orientation "
                f"{result['orientation_rms_deg']:.3f} ({result['orientation_max_deg']:.2f}) deg"
                f" | identified {result['folds'][0]['identified']}, weights used {used}, "
                f"prior scales {chosen}, weight warned of in {warned} of 5 folds, "
                f"condition {min(f['condition'] for f in result['folds']):.0f}-"
                f"{max(f['condition'] for f in result['folds']):.0f}, least determined "
                + ", ".join(sorted({f["least_determined"][0] for f in result["folds"]}))
                + " +-"
                + "/".join(f"{f['least_determined'][1] * 1e3:.0f}" for f in result["folds"])
                + f" mm, {result['seconds']:.0f} s",
                flush=True,
            )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
