"""The full geometric model on real point data of a humanoid's torso and arm: TALOS' left arm.

figaroh-examples publishes one session of 61 static postures of TALOS' torso (2 joints) and left
arm (7 joints), each with the position ``x1, y1, z1`` [m] of a point on the gripper in the frame
of a fixed board (``examples/talos/data/talos_left_arm_02_10_contact.csv``, with the URDF
``examples/talos/urdf/talos_full_v2.urdf``; ``docs/real-data.md``, section 13, says where they
are). FIGAROH's TALOS example calibrates the chain to ``gripper_left_base_link``, the measured
frame here: ``base`` is the URDF root's pose in the board frame, ``marker`` the point in
``gripper_left_base_link``. With one session, the held-out evidence is the one-session 5-fold
split of :mod:`kfold` (seed 0; folds of 13, 12, 12, 12, 12 postures): each model is fitted on
four folds alone and judged on the fifth, the training frames carried over, and the 61 held-out
position errors are pooled (RMS and max of the error norm [mm]).

Models (:mod:`kfold`): ``registration`` (base and marker, nominal joints; 9), ``translations``
and ``offsets`` (presets with base and marker), ``full`` (the library's default full model with
base and marker, priors chosen by cross-validation on each fold's training rows; ``--prior-scale``
fixes the scale instead). The torso and arm joints not logged (legs, right arm, head, grippers)
are locked at their neutral position, as FIGAROH's driver does.

Usage::

    python examples/real/talos_contact.py URDF talos_left_arm_02_10_contact.csv
        [--models registration,translations,offsets,full] [--prior-scale S|none] [--json out.json]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kfold import MODELS, fixed_prior_scales, held_out, write_json  # noqa: E402

from adaptkin.io.mocap import read_static_postures  # noqa: E402
from adaptkin.model.robot import Robot, URDFWarning  # noqa: E402

FRAME = "gripper_left_base_link"
#: sha256 of figaroh-examples' talos_left_arm_02_10_contact.csv (commit c0b5c7f)
SHA256 = "36b7a3b92f468b6ee7c0aa1e204c9a2126c84869c778ad34dc061c80aeb25919"


def load(urdf: Path) -> Robot:
    """The TALOS URDF (figaroh-examples' copy has no mimic joints; example-robot-data's gripper
    mimic joints load as independent joints, off the measured chain, with a URDFWarning)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFWarning)
        return Robot.from_urdf(urdf)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument(
        "data", type=Path, help="figaroh-examples' talos_left_arm_02_10_contact.csv"
    )
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--frame", default=FRAME, help="measured frame")
    parser.add_argument(
        "--prior-scale",
        help="fix the prior scale (a number or 'none'); default: cross-validation on each fold",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    scales = fixed_prior_scales(args.prior_scale)
    digest = hashlib.sha256(args.data.read_bytes()).hexdigest()
    robot = load(args.urdf)
    log = read_static_postures(args.data, robot=robot)
    check = "as published" if digest == SHA256 else f"{digest} (NOT the published file)"
    print(f"{args.data.name}: {len(log)} postures of {len(log.joints)} joints, sha256 {check}")
    print("5-fold within one session (weaker than held-out sessions); every posture held out "
          "once; pooled RMS (max) of the position error [mm]")  # fmt: skip
    results = []
    for model in args.models.split(","):
        result = held_out(robot, log, model, None, args.frame, None, scales)
        results.append(result)
        folds = result["folds"]
        print(
            f"  {model:12s}: {result['position_rms_mm']:.2f} ({result['position_max_mm']:.1f}) mm"
            f" | identified {sorted({f['identified'] for f in folds})}, fitted "
            f"{[f['fitted'] for f in folds]}, prior scales {[f['prior_scale'] for f in folds]}, "
            f"train {min(f['train_position_rms_mm'] for f in folds):.2f}-"
            f"{max(f['train_position_rms_mm'] for f in folds):.2f} mm, condition "
            f"{min(f['condition'] for f in folds):.3g}-{max(f['condition'] for f in folds):.3g}"
            f", Gauss-Newton steps {[f['iterations'] for f in folds]}"
            + ("" if all(f["converged"] for f in folds) else " (a fold stopped at the limit)")
            + f", {result['seconds']:.0f} s",
            flush=True,
        )
    write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
