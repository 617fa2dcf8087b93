"""adaptkin's D-optimal postures beside FIGAROH's posture selection (``bench`` extra).

Same arm (UR5, ``tool0``, position measurements, 0.1 mm noise), same model (the full geometric
model: every chain origin's translation and rotation, joint offsets, the marker position;
FIGAROH's own selection uses its ``full_params`` model with the tool frame unknown) and the same
seeded candidates; at equal N, each design's predicted held-out error and the measured one over
seeded simulated calibrations (``adaptkin.apps.plan_peer``). Prints one markdown table per N.
Run: ``python examples/plan_vs_figaroh.py [--candidates 300] [--seeds 30] [--postures 15 30]
[--prior 8] [--only adaptkin-prior]``.
"""

from __future__ import annotations

import argparse

from adaptkin.apps.plan_peer import compare_with_figaroh, comparison_lines
from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.model.task import Task

parser = argparse.ArgumentParser()
parser.add_argument("--robot", default="ur5")
parser.add_argument("--model", default="full", choices=["translations", "offsets", "full"])
parser.add_argument("--candidates", type=int, default=300)
parser.add_argument("--seeds", type=int, default=30)
parser.add_argument("--postures", type=int, nargs="+", default=[15, 30])
parser.add_argument("--prior", type=int, default=8, help="draws of the adaptkin-prior design")
parser.add_argument("--only", nargs="+", help="score only these designs (and figaroh-detmax)")
args = parser.parse_args()

robot = load_robot(args.robot)
frame = "tool0"
task = Task.create(robot, frame, "x,y,z", chain_joints(robot, frame), square=False)
for N in args.postures:
    rows = compare_with_figaroh(
        robot,
        task,
        args.model,
        False,
        True,
        N,
        1e-4,
        args.candidates,
        200,
        0,
        args.seeds,
        args.prior,
        args.only,
    )
    print(f"\n{args.robot}, model {args.model} + marker, {args.candidates} candidates, N = {N}, "
          f"noise 0.1 mm, {args.seeds} seeds\n")  # fmt: skip
    print("\n".join(comparison_lines(rows)))
