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
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kfold import fixed_prior_scales, held_out, protocol_folds, write_json  # noqa: E402,F401

from adaptkin.io.mocap import read_static_postures  # noqa: E402
from adaptkin.model.robot import Robot  # noqa: E402

FRAME = "tool0"
TOOL_JOINT = "flange-tool0"
#: sha256 of calibration.csv frozen by figaroh-examples' hand_eye_protocol.yaml (version 1)
SHA256 = "31d5a3d56cbb5ea3f69775a3f2620bbe31cb750e68c6a2258ed585c3f01cdfd6"
MODELS = ("registration", "offsets", "full")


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
    scales = fixed_prior_scales(args.prior_scale)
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
    write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
