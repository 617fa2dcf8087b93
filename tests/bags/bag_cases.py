"""What the bag tests share: the simulated UR5 recording's settings and the bag formats."""

from __future__ import annotations

JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
Q0 = [0.0, -1.2, 1.2, -1.5, -1.5, 0.0]
LATENCY = 0.037
DROPPED = (8.0, 8.5)
#: storage -> (message type written, child frame read)
FORMATS = {"ros1": ("pose", None), "sqlite3": ("tf", "marker"), "mcap": ("point", None)}
